// backends/reference/reference_backend.cpp - buffers in host memory, kernels from this folder.
#include <algorithm>
#include <cmath>

#include "pyramid_flow.h"
#include "reference.h"

namespace daa::reference {
namespace {

struct HostBuffer final : detail::Buffer {
  explicit HostBuffer(detail::MemoryCounter& counter) : counter(counter) {}
  ~HostBuffer() override { counter.remove(bytes.size()); }
  detail::MemoryCounter& counter;
  std::vector<unsigned char> bytes;
  ConstImageView view() const { return ConstImageView(bytes.data(), type, width, height, width); }
  ImageView view() { return ImageView(bytes.data(), type, width, height, width); }
};

const HostBuffer& host(const detail::Buffer& b) { return static_cast<const HostBuffer&>(b); }
HostBuffer& host(detail::Buffer& b) { return static_cast<HostBuffer&>(b); }

class ReferenceBackend final : public detail::Backend {
 public:
  std::string name() const override { return "reference"; }
  DeviceInfo device() const override { return {"host cpu (scalar reference)", "", DAA_VERSION_STRING, "cpu"}; }

  std::unique_ptr<detail::Buffer> allocate(PixelType type, int width, int height) override {
    auto b = std::make_unique<HostBuffer>(memory_);
    b->type = type;
    b->width = width;
    b->height = height;
    b->bytes.resize(b->Buffer::bytes());
    memory_.add(b->bytes.size());
    return b;
  }
  void upload(ConstImageView src, detail::Buffer& dst) override { copy_image(src, host(dst).view()); }
  void download(const detail::Buffer& src, ImageView dst) override { copy_image(host(src).view(), dst); }

  void morph(const detail::Buffer& in, detail::Buffer& bright, detail::Buffer& dark, const MorphParams& p) override {
    reference::morph(host(in).view(), host(bright).view(), host(dark).view(), p.w);
  }

  std::vector<detail::RawCandidate> select(const detail::Buffer& response, const detail::Buffer* mask,
                                           const detail::SelectArgs& args) override {
    ConstImageView m;
    if (mask) m = host(*mask).view();
    return reference::select(host(response).view(), mask ? &m : nullptr, args);
  }

  bool refines_fits() const override { return true; }
  bool runs(FlowVariant) const override { return true; }
  std::vector<Fit> fit(const detail::Buffer& frame, std::span<const Point> at, const detail::FitTemplates& t,
                       const void*) override {
    std::vector<Fit> out;
    out.reserve(at.size());
    for (const Point& p : at) out.push_back(reference::fit(host(frame).view(), p, t));
    return out;
  }

  void horn_schunck(const detail::Buffer& i1, const detail::Buffer& i2, detail::Buffer& u, detail::Buffer& v,
                    const detail::FlowArgs& args) override {
    reference::horn_schunck(host(i1).view(), host(i2).view(), host(u).view(), host(v).view(), args.params);
    const auto& uu = host(u);
    const auto& vv = host(v);
    const std::size_t n = static_cast<std::size_t>(u.width) * u.height;
    const float* pu = reinterpret_cast<const float*>(uu.bytes.data());
    const float* pv = reinterpret_cast<const float*>(vv.bytes.data());
    for (std::size_t i = 0; i < n; ++i) {
      const float m2 = pu[i] * pu[i] + pv[i] * pv[i];
      if (args.magnitude) reinterpret_cast<float*>(host(*args.magnitude).bytes.data())[i] = m2;
      if (args.mask) host(*args.mask).bytes[i] = m2 > args.params.tau ? 255 : 0;
    }
  }

  // ---- K5 primitives (backend.h; pyramid_primitives.cpp)
  std::pair<double, double> pyramid_range(const detail::Buffer& i1, const detail::Buffer& i2) override {
    return pyramid::range(host(i1).view(), host(i2).view());
  }
  void pyramid_normalise(const detail::Buffer& in, detail::Buffer& out, double lo, double hi) override {
    pyramid::normalise(host(in).view(), host(out).view(), lo, hi);
  }
  void pyramid_blur(const detail::Buffer& in, detail::Buffer&, detail::Buffer& out,
                    std::span<const double> weights) override {
    pyramid::blur(host(in).view(), host(out).view(), weights);
  }
  void pyramid_reduce(const detail::Buffer& in, detail::Buffer& out) override {
    pyramid::reduce(host(in).view(), host(out).view());
  }
  void pyramid_prolong(const detail::Buffer& coarse, detail::Buffer& fine) override {
    pyramid::prolong(host(coarse).view(), host(fine).view());
  }
  void pyramid_gradient(const detail::Buffer& b, detail::Buffer& bx, detail::Buffer& by) override {
    pyramid::gradient(host(b).view(), host(bx).view(), host(by).view());
  }
  void pyramid_warp(const detail::Buffer& a, const detail::Buffer& b, const detail::Buffer& bx,
                    const detail::Buffer& by, const detail::Buffer& u, const detail::Buffer& v, detail::Buffer& ix,
                    detail::Buffer& iy, detail::Buffer& it) override {
    pyramid::warp(host(a).view(), host(b).view(), host(bx).view(), host(by).view(), host(u).view(), host(v).view(),
                  host(ix).view(), host(iy).view(), host(it).view());
  }
  void pyramid_sweeps(const detail::Buffer& ix, const detail::Buffer& iy, const detail::Buffer& it, detail::Buffer& u,
                      detail::Buffer& v, detail::Buffer*, detail::Buffer*, const FlowParams& p) override {
    pyramid::sweeps(host(ix).view(), host(iy).view(), host(it).view(), host(u).view(), host(v).view(), p);
  }
  void pyramid_magnitude(const detail::Buffer& u, const detail::Buffer& v, detail::Buffer* magnitude,
                         detail::Buffer* mask, double tau) override {
    const std::size_t n = static_cast<std::size_t>(u.width) * u.height;
    const float* pu = reinterpret_cast<const float*>(host(u).bytes.data());
    const float* pv = reinterpret_cast<const float*>(host(v).bytes.data());
    for (std::size_t i = 0; i < n; ++i) {
      const float m2 = pu[i] * pu[i] + pv[i] * pv[i];
      if (magnitude) reinterpret_cast<float*>(host(*magnitude).bytes.data())[i] = m2;
      if (mask) host(*mask).bytes[i] = m2 > tau ? 255 : 0;
    }
  }
};

}  // namespace

double intensity(ConstImageView image, int x, int y) {
  switch (image.type) {
    case PixelType::u8:
      return image.row<std::uint8_t>(y)[x] / 255.0;
    case PixelType::u16:
      return image.row<std::uint16_t>(y)[x] / 65535.0;
    case PixelType::f32:
      return image.row<float>(y)[x];
  }
  return 0.0;
}

double intensity_clamped(ConstImageView image, int x, int y) {
  return intensity(image, std::clamp(x, 0, image.width - 1), std::clamp(y, 0, image.height - 1));
}

detail::BackendEntry registry_entry() {
  detail::BackendEntry e;
  e.name = "reference";
  e.priority = 0;
  e.probe = [] { return std::vector<DeviceInfo>{ReferenceBackend().device()}; };
  e.open = [](const std::string& selector, const detail::OpenOptions&) -> std::unique_ptr<detail::Backend> {
    detail::pick_device("reference", {"cpu"}, 0, selector);
    return std::make_unique<ReferenceBackend>();
  };
  return e;
}

}  // namespace daa::reference
