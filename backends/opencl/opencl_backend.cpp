// backends/opencl/opencl_backend.cpp - the Backend implementation: buffers, transfers, and
// the calls into one launcher per kernel.
#include "backends/opencl/opencl_backend.h"

#include <cstdlib>

#include "backends/opencl/launchers.h"

namespace daa::opencl {
namespace {

DeviceInfo info_of(const DeviceDesc& d) { return {d.name, d.vendor, d.driver, d.type_name()}; }

class OpenCLBackend final : public detail::Backend {
 public:
  explicit OpenCLBackend(DeviceDesc device) : rt_(std::move(device)) {}

  std::string name() const override { return "opencl"; }
  DeviceInfo device() const override { return info_of(rt_.device()); }
  detail::Limits limits() const override { return {rt_.max_alloc()}; }
  bool usable() const override { return !rt_.lost(); }

  std::unique_ptr<detail::Buffer> allocate(PixelType type, int width, int height) override {
    auto b = std::make_unique<ClBuffer>();
    b->type = type;
    b->width = width;
    b->height = height;
    const std::size_t bytes = b->bytes();
    if (bytes > rt_.max_alloc())
      throw Error(ErrorCategory::out_of_memory, "opencl: a buffer of " + std::to_string(bytes) +
                                                    " bytes exceeds the device's largest allocation of " +
                                                    std::to_string(rt_.max_alloc()) + " bytes on '" +
                                                    rt_.device().name + "'");
    b->mem = DeviceMemory(rt_.context(), bytes, memory_);
    return b;
  }

  void upload(ConstImageView src, detail::Buffer& dst) override {
    const std::size_t ps = pixel_size(src.type), row = ps * static_cast<std::size_t>(src.width);
    if (src.stride == static_cast<std::size_t>(src.width)) {
      check(clEnqueueWriteBuffer(rt_.queue(), cl(dst).mem.get(), CL_TRUE, 0, row * src.height, src.data, 0, nullptr,
                                 nullptr),
            "clEnqueueWriteBuffer");
    } else {
      const std::size_t origin[3] = {0, 0, 0}, region[3] = {row, static_cast<std::size_t>(src.height), 1};
      check(clEnqueueWriteBufferRect(rt_.queue(), cl(dst).mem.get(), CL_TRUE, origin, origin, region, row, 0,
                                     ps * src.stride, 0, src.data, 0, nullptr, nullptr),
            "clEnqueueWriteBufferRect");
    }
  }

  void download(const detail::Buffer& src, ImageView dst) override {
    const std::size_t ps = pixel_size(dst.type), row = ps * static_cast<std::size_t>(dst.width);
    if (dst.stride == static_cast<std::size_t>(dst.width)) {
      check(clEnqueueReadBuffer(rt_.queue(), cl(src).mem.get(), CL_TRUE, 0, row * dst.height, dst.data, 0, nullptr,
                                nullptr),
            "clEnqueueReadBuffer");
    } else {
      const std::size_t origin[3] = {0, 0, 0}, region[3] = {row, static_cast<std::size_t>(dst.height), 1};
      check(clEnqueueReadBufferRect(rt_.queue(), cl(src).mem.get(), CL_TRUE, origin, origin, region, row, 0,
                                    ps * dst.stride, 0, dst.data, 0, nullptr, nullptr),
            "clEnqueueReadBufferRect");
    }
  }

  void morph(const detail::Buffer& in, detail::Buffer& bright, detail::Buffer& dark, const MorphParams& p) override {
    launch_morph(rt_, cl(in), cl(bright), cl(dark), p.w);
    rt_.finish();
  }

  std::vector<detail::RawCandidate> select(const detail::Buffer& response, const detail::Buffer* mask,
                                           const detail::SelectArgs& args) override {
    return launch_select(rt_, cl(response), mask ? &cl(*mask) : nullptr, args, select_scratch_, memory_);
  }

  std::shared_ptr<const void> make_fit_plan(std::shared_ptr<const detail::FitTemplates> t) override {
    return opencl::make_fit_plan(rt_, std::move(t), memory_);
  }

  std::vector<Fit> fit(const detail::Buffer& frame, std::span<const Point> at, const detail::FitTemplates& t,
                       const void* plan) override {
    // The host always passes the plan this backend made; without one, make it for this call.
    if (plan) return launch_fit(rt_, cl(frame), at, *static_cast<const ClFitPlan*>(plan), memory_);
    auto own = opencl::make_fit_plan(rt_, std::make_shared<detail::FitTemplates>(t), memory_);
    return launch_fit(rt_, cl(frame), at, *static_cast<const ClFitPlan*>(own.get()), memory_);
  }

  std::unique_ptr<detail::PipelineImpl> make_pipeline(const PipelineConfig& config) override {
    return make_frame_pipeline(rt_, memory_, config);
  }

  void horn_schunck(const detail::Buffer& i1, const detail::Buffer& i2, detail::Buffer& u, detail::Buffer& v,
                    const detail::FlowArgs& args) override {
    if (args.params.variant == FlowVariant::gauss_seidel_lex)
      throw Error(ErrorCategory::unsupported,
                  "variant = gauss_seidel_lex is reference-only (raster order is sequential); backend 'opencl' runs "
                  "jacobi, gauss_seidel (four-colour) and sor");
    launch_horn_schunck(rt_, cl(i1), cl(i2), cl(u), cl(v), args, k4_fuse(args.params.variant, rt_.device().is_cpu()), memory_);
    rt_.finish();
  }

 private:
  Runtime rt_;
  SelectScratch select_scratch_;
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
  e.open = [](const std::string& selector) -> std::unique_ptr<detail::Backend> {
    return std::make_unique<OpenCLBackend>(select_device(enumerate_devices(), selector));
  };
  return e;
}

}  // namespace daa::opencl
