// backends/opencl/opencl_backend.cpp - the Backend implementation: buffers, transfers, and
// the calls into one launcher per kernel.
#include "backends/opencl/opencl_backend.h"

#include "backends/opencl/launchers.h"
#include "backends/opencl/pyramid_flow.h"

namespace daa::opencl {
namespace {

DeviceInfo info_of(const DeviceDesc& d) { return {d.name, d.vendor, d.driver, d.type_name()}; }

class OpenCLBackend final : public detail::Backend {
 public:
  OpenCLBackend(DeviceDesc device, Tuning tuning) : rt_(std::move(device), std::move(tuning)) {}

  std::string name() const override { return "opencl"; }
  DeviceInfo device() const override { return info_of(rt_.device()); }
  // The largest image: device memory. An image above the largest single allocation
  // (CL_DEVICE_MAX_MEM_ALLOC_SIZE, or the max_alloc_bytes option) is held as row bands, and
  // the host runs the kernels on windows of it (host/src/bands.cpp).
  detail::Limits limits() const override {
    return {static_cast<std::size_t>(rt_.device().global_mem), rt_.max_alloc()};
  }
  bool usable() const override { return !rt_.lost(); }
  detail::FaultPlan* faults() override { return &rt_.faults(); }

  std::unique_ptr<detail::Buffer> allocate(PixelType type, int width, int height) override {
    const std::size_t bytes = pixel_size(type) * static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
    if (bytes > limits().max_buffer_bytes)
      throw Error(ErrorCategory::out_of_memory,
                  "opencl: an image of " + std::to_string(bytes) + " bytes exceeds the device's memory of " +
                      std::to_string(limits().max_buffer_bytes) + " bytes on '" + rt_.device().name + "'");
    return allocate_image(rt_, type, width, height, memory_);
  }
  void upload(ConstImageView src, detail::Buffer& dst) override { upload_image(rt_, src, cl(dst)); }
  void download(const detail::Buffer& src, ImageView dst) override { download_image(rt_, cl(src), dst); }
  void copy_rows(const detail::Buffer& src, int y0, int y1, detail::Buffer& dst, int dst_y) override {
    opencl::copy_rows(rt_, cl(src), y0, y1, cl(dst), dst_y);
  }
  void finish() override { rt_.finish(); }
  // The second in-order queue: frame N+1's upload overlaps frame N's kernels (FrameStream).
  bool uploads_concurrently() const override { return true; }
  void upload_concurrently(ConstImageView src, detail::Buffer& dst) override {
    upload_image(rt_, src, cl(dst), rt_.transfer_queue());
  }

  void morph(const detail::Buffer& in, detail::Buffer& bright, detail::Buffer& dark, const MorphParams& p) override {
    launch_morph(rt_, cl(in), cl(bright), cl(dark), p.w);
    rt_.finish();
  }
  std::vector<detail::RawCandidate> select(const detail::Buffer& response, const detail::Buffer* mask,
                                           const detail::SelectArgs& args) override {
    return launch_select(rt_, cl(response), mask ? &cl(*mask) : nullptr, args, select_scratch_, memory_);
  }
  // The candidate list holds one 8-byte slot per (q+1)^2 pixels and must fit one allocation.
  long long select_max_rows(int width, int radius) const override {
    const std::size_t cols = static_cast<std::size_t>((width + radius) / (radius + 1));
    return static_cast<long long>(rt_.max_alloc() / (cols * 8)) * (radius + 1);
  }
  void release_scratch() override { select_scratch_.list.reset(); }
  void reserve_select(int width, int rows, int radius) override {
    reserve_select_scratch(rt_, width, rows, radius, select_scratch_, memory_);
  }

  std::shared_ptr<const void> make_fit_plan(std::shared_ptr<const detail::FitTemplates> t) override {
    return opencl::make_fit_plan(rt_, std::move(t), memory_);
  }
  std::vector<Fit> fit(const detail::Buffer& frame, std::span<const Point> at, const detail::FitTemplates&,
                       const void* plan) override {
    return launch_fit(rt_, cl(frame), at, *static_cast<const ClFitPlan*>(plan), memory_);
  }

  void horn_schunck(const detail::Buffer& i1, const detail::Buffer& i2, detail::Buffer& u, detail::Buffer& v,
                    const detail::FlowArgs& args) override {
    launch_horn_schunck(rt_, cl(i1), cl(i2), cl(u), cl(v), args, k4_fuse(rt_, args.params.variant), memory_);
    rt_.finish();
  }

  // ---- K5 primitives (backend.h), launched by pyramid_flow.cpp
  std::pair<double, double> pyramid_range(const detail::Buffer& i1, const detail::Buffer& i2) override {
    return pyramid_.range(cl(i1), cl(i2));
  }
  void pyramid_normalise(const detail::Buffer& in, detail::Buffer& out, double lo, double hi) override {
    pyramid_.normalise(cl(in), cl(out), lo, hi);
  }
  void pyramid_blur(const detail::Buffer& in, detail::Buffer& tmp, detail::Buffer& out,
                    std::span<const double> weights) override {
    pyramid_.blur(cl(in), cl(tmp), cl(out), weights);
  }
  void pyramid_reduce(const detail::Buffer& in, detail::Buffer& out) override { pyramid_.reduce(cl(in), cl(out)); }
  void pyramid_prolong(const detail::Buffer& coarse, detail::Buffer& fine) override {
    pyramid_.prolong(cl(coarse), cl(fine));
  }
  void pyramid_gradient(const detail::Buffer& b, detail::Buffer& bx, detail::Buffer& by) override {
    pyramid_.gradient(cl(b), cl(bx), cl(by));
  }
  void pyramid_warp(const detail::Buffer& a, const detail::Buffer& b, const detail::Buffer& bx,
                    const detail::Buffer& by, const detail::Buffer& u, const detail::Buffer& v, detail::Buffer& ix,
                    detail::Buffer& iy, detail::Buffer& it) override {
    pyramid_.warp(cl(a), cl(b), cl(bx), cl(by), cl(u), cl(v), cl(ix), cl(iy), cl(it));
  }
  void pyramid_sweeps(const detail::Buffer& ix, const detail::Buffer& iy, const detail::Buffer& it, detail::Buffer& u,
                      detail::Buffer& v, detail::Buffer* next_u, detail::Buffer* next_v, const FlowParams& p) override {
    pyramid_.sweeps(cl(ix), cl(iy), cl(it), cl(u), cl(v), next_u ? &cl(*next_u) : nullptr,
                    next_v ? &cl(*next_v) : nullptr, p);
  }
  void pyramid_magnitude(const detail::Buffer& u, const detail::Buffer& v, detail::Buffer* magnitude,
                         detail::Buffer* mask, double tau) override {
    pyramid_.magnitude(cl(u), cl(v), magnitude ? &cl(*magnitude) : nullptr, mask ? &cl(*mask) : nullptr, tau);
  }

 private:
  Runtime rt_;
  SelectScratch select_scratch_;
  PyramidLauncher pyramid_{rt_, memory_};  // K5
};

}  // namespace

detail::BackendEntry registry_entry() {
  detail::BackendEntry e;
  e.name = "opencl";
  e.priority = 10;
  e.probe = [] {
    std::vector<DeviceInfo> out;
    for (const auto& d : enumerate_devices()) out.push_back(info_of(d));
    return out;
  };
  e.options = {
      {"max_alloc_bytes", "", {}, "bytes: lowers the largest allocation (tests of the tiler)"},
      {"k1", "K1", {"local", "register", "vector"}, "K1 path: local on GPUs, vector on CPUs"},
      {"k1_rows", "", {}, "K1 rows per work-item (vector 8; register 16 on CPUs, 4 on GPUs)"},
      {"k1_group", "", {}, "K1 work-group width cap"},
      {"k4_fuse", "K4", {"1", "4"}, "K4 sweeps per launch: 1 (plain) on CPUs, 8 jacobi / 2 colour on GPUs"},
  };
  for (auto& spec : detail::fault_options()) e.options.push_back(std::move(spec));
  e.open = [](const std::string& selector, const detail::OpenOptions& o) -> std::unique_ptr<detail::Backend> {
    Tuning t;
    t.max_alloc_bytes = static_cast<std::size_t>(o.integer("max_alloc_bytes", 1, 1LL << 50, 0));
    t.k1 = o.choice("k1", {"local", "register", "vector"}, "");
    t.k1_rows = static_cast<int>(o.integer("k1_rows", 1, 64, 0));
    t.k1_group = static_cast<int>(o.integer("k1_group", 1, 1024, 0));
    t.k4_fuse = static_cast<int>(o.integer("k4_fuse", 1, 64, 0));
    t.faults = detail::FaultPlan(o);
    return std::make_unique<OpenCLBackend>(select_device(enumerate_devices(), selector), std::move(t));
  };
  return e;
}

}  // namespace daa::opencl
