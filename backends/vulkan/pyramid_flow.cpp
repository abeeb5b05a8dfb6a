// backends/vulkan/pyramid_flow.cpp - K5's device primitives on Vulkan: one dispatch of
// kernels/pyramid_flow/pyramid_flow.comp per step (its OP specialisation), and K4's own sweep
// shaders (horn_schunck.comp colour steps, horn_schunck_jacobi.comp) on the warp's Ix, Iy, It.
// Images are bound whole: the host bands those above one descriptor's range
// (host/src/bands_pyramid.cpp).
#include <algorithm>
#include <cmath>
#include <cstring>

#include "horn_schunck_push.h"
#include "spirv/pyramid_flow.h"
#include "vulkan_internal.h"

namespace daa::vulkan {
namespace {

struct PyramidPush {
  std::int32_t width, height, stride, width2, height2, stride2, radius;
  float lo, range;
};
static_assert(sizeof(PyramidPush) == 36);

enum Op : std::int32_t { kRange = 0, kNormalise, kBlurRows, kBlurCols, kReduce, kProlong, kGradient, kWarp };
constexpr std::uint32_t kRangeRun = 64;  // RUN in pyramid_flow.comp
constexpr int kDispatchesPerSubmit = 64;

float float_at_or_below(double t) {
  float f = static_cast<float>(t);
  if (static_cast<double>(f) > t) f = std::nextafter(f, -INFINITY);
  return f;
}

}  // namespace

Kernel& VulkanBackend::pyramid_kernel() {
  if (!pf_k_) pf_k_ = std::make_unique<Kernel>(dev_, kSpirv_pyramid_flow, 9, 36, "pyramid_flow");
  return *pf_k_;
}

void VulkanBackend::pyramid_dispatch(std::int32_t op, std::int32_t pixel, std::initializer_list<Binding> buffers,
                                     const void* push, std::uint32_t invocations) {
  // Unused bindings get a valid buffer (the first one); the shader does not touch them.
  std::vector<Binding> all(buffers);
  while (all.size() < 9) all.push_back(all.front());
  Batch batch(dev_);
  const std::int32_t wg = static_cast<std::int32_t>(dev_.work_group_size());
  batch.dispatch(pyramid_kernel(), {wg, op, pixel},
                 {all[0], all[1], all[2], all[3], all[4], all[5], all[6], all[7], all[8]}, push, invocations);
  batch.submit();
}

std::pair<double, double> VulkanBackend::pyramid_range(const detail::Buffer& i1b, const detail::Buffer& i2b) {
  const ImageBuffer &i1 = image(i1b), &i2 = image(i2b);
  if (!pf_range_) pf_range_ = dev_.allocate(16);
  const std::uint32_t init[4] = {0xffffffffu, 0u, 0u, 0u};
  write(*pf_range_, init, sizeof init);
  const PyramidPush pp{i1.width, i1.height, i1.stride, 0, 0, 0, 0, 0.0f, 0.0f};
  const std::uint32_t runs = (static_cast<std::uint32_t>(i1.width) + kRangeRun - 1) / kRangeRun;
  pyramid_dispatch(kRange, pixel_code(i1.type),
                   {i1.mem.get(), i2.mem.get(), i1.mem.get(), i1.mem.get(), i1.mem.get(), i1.mem.get(), i1.mem.get(),
                    i1.mem.get(), pf_range_.get()},
                   &pp, runs * static_cast<std::uint32_t>(i1.height));
  std::uint32_t keys[4];
  read(*pf_range_, sizeof keys, keys);
  auto value = [](std::uint32_t k) {
    const std::uint32_t u = (k & 0x80000000u) ? (k & 0x7fffffffu) : ~k;
    float f;
    std::memcpy(&f, &u, sizeof f);
    return static_cast<double>(f);
  };
  const double scale = i1.type == PixelType::u8 ? 255.0 : i1.type == PixelType::u16 ? 65535.0 : 1.0;
  return {value(keys[0]) / scale, value(keys[1]) / scale};
}

void VulkanBackend::pyramid_normalise(const detail::Buffer& inb, detail::Buffer& outb, double lo, double hi) {
  const ImageBuffer& in = image(inb);
  ImageBuffer& out = image(outb);
  const PyramidPush pp{in.width, in.height, in.stride, 0, 0, 0, 0, static_cast<float>(lo), static_cast<float>(hi - lo)};
  pyramid_dispatch(kNormalise, pixel_code(in.type), {in.mem.get(), in.mem.get(), out.mem.get()}, &pp,
                   static_cast<std::uint32_t>(in.width) * static_cast<std::uint32_t>(in.height));
}

void VulkanBackend::pyramid_blur(const detail::Buffer& inb, detail::Buffer& tmpb, detail::Buffer& outb,
                                 std::span<const double> weights) {
  const ImageBuffer& in = image(inb);
  ImageBuffer &tmp = image(tmpb), &out = image(outb);
  // The weights of the last few sigmas stay on the device (a plan uses two).
  const std::vector<double> key(weights.begin(), weights.end());
  const Allocation* g = nullptr;
  for (auto& [k, a] : pf_weights_)
    if (k == key) g = a.get();
  if (!g) {
    std::vector<float> f(weights.begin(), weights.end());
    auto a = dev_.allocate(std::max<std::size_t>(16, f.size() * sizeof(float)));
    write(*a, f.data(), f.size() * sizeof(float));
    if (pf_weights_.size() >= 8) pf_weights_.erase(pf_weights_.begin());
    pf_weights_.emplace_back(key, std::move(a));
    g = pf_weights_.back().second.get();
  }
  const std::int32_t r = static_cast<std::int32_t>(weights.size() / 2);
  const PyramidPush pp{in.width, in.height, in.stride, 0, 0, 0, r, 0.0f, 0.0f};
  const std::uint32_t n = static_cast<std::uint32_t>(in.width) * static_cast<std::uint32_t>(in.height);
  pyramid_dispatch(
      kBlurRows, 2,
      {in.mem.get(), in.mem.get(), in.mem.get(), tmp.mem.get(), in.mem.get(), in.mem.get(), in.mem.get(), g}, &pp, n);
  pyramid_dispatch(
      kBlurCols, 2,
      {in.mem.get(), in.mem.get(), tmp.mem.get(), out.mem.get(), in.mem.get(), in.mem.get(), in.mem.get(), g}, &pp, n);
}

void VulkanBackend::pyramid_reduce(const detail::Buffer& inb, detail::Buffer& outb) {
  const ImageBuffer& in = image(inb);
  ImageBuffer& out = image(outb);
  const PyramidPush pp{out.width, out.height, out.stride, in.width, in.height, in.stride, 0, 0.0f, 0.0f};
  pyramid_dispatch(kReduce, 2, {in.mem.get(), in.mem.get(), in.mem.get(), out.mem.get()}, &pp,
                   static_cast<std::uint32_t>(out.width) * static_cast<std::uint32_t>(out.height));
}

void VulkanBackend::pyramid_prolong(const detail::Buffer& coarseb, detail::Buffer& fineb) {
  const ImageBuffer& c = image(coarseb);
  ImageBuffer& f = image(fineb);
  const PyramidPush pp{f.width, f.height, f.stride, c.width, c.height, c.stride, 0, 0.0f, 0.0f};
  pyramid_dispatch(kProlong, 2, {c.mem.get(), c.mem.get(), c.mem.get(), f.mem.get()}, &pp,
                   static_cast<std::uint32_t>(f.width) * static_cast<std::uint32_t>(f.height));
}

void VulkanBackend::pyramid_gradient(const detail::Buffer& bb, detail::Buffer& bxb, detail::Buffer& byb) {
  const ImageBuffer& b = image(bb);
  const PyramidPush pp{b.width, b.height, b.stride, 0, 0, 0, 0, 0.0f, 0.0f};
  pyramid_dispatch(kGradient, 2, {b.mem.get(), b.mem.get(), b.mem.get(), image(bxb).mem.get(), image(byb).mem.get()},
                   &pp, static_cast<std::uint32_t>(b.width) * static_cast<std::uint32_t>(b.height));
}

void VulkanBackend::pyramid_warp(const detail::Buffer& a, const detail::Buffer& b, const detail::Buffer& bx,
                                 const detail::Buffer& by, const detail::Buffer& u, const detail::Buffer& v,
                                 detail::Buffer& ix, detail::Buffer& iy, detail::Buffer& it) {
  const ImageBuffer& A = image(a);
  const PyramidPush pp{A.width, A.height, A.stride, 0, 0, 0, 0, 0.0f, 0.0f};
  pyramid_dispatch(kWarp, 2,
                   {A.mem.get(), image(b).mem.get(), image(bx).mem.get(), image(by).mem.get(), image(u).mem.get(),
                    image(v).mem.get(), image(ix).mem.get(), image(iy).mem.get(), image(it).mem.get()},
                   &pp, static_cast<std::uint32_t>(A.width) * static_cast<std::uint32_t>(A.height));
}

void VulkanBackend::pyramid_sweeps(const detail::Buffer& ixb, const detail::Buffer& iyb, const detail::Buffer& itb,
                                   detail::Buffer& ub, detail::Buffer& vb, detail::Buffer* next_u,
                                   detail::Buffer* next_v, const FlowParams& p) {
  ImageBuffer &u = image(ub), &v = image(vb);
  const Allocation *gx = image(ixb).mem.get(), *gy = image(iyb).mem.get(), *gt = image(itb).mem.get();
  const std::int32_t W = u.width, H = u.height, stride = u.stride;
  const float alpha2 = static_cast<float>(p.alpha * p.alpha);
  const std::int32_t wg = static_cast<std::int32_t>(dev_.work_group_size());
  Batch batch(dev_);
  int dispatches = 0;
  auto flush = [&] {
    batch.barrier();
    if (++dispatches % kDispatchesPerSubmit == 0) batch.submit();
  };
  if (p.variant == FlowVariant::jacobi) {
    // K4's horn_schunck_jacobi.comp, ping-ponging with the plan's second pair.
    const Allocation *a_u = u.mem.get(), *a_v = v.mem.get(), *b_u = image(*next_u).mem.get(),
                     *b_v = image(*next_v).mem.get();
    const JacobiPush jp{W, H, stride, alpha2};
    const std::uint32_t n = static_cast<std::uint32_t>(stride) / kSweepRun *
                            ((static_cast<std::uint32_t>(H) + kJacobiRows - 1) / kJacobiRows);
    for (int i = 0; i < p.iterations; ++i) {
      batch.dispatch(hs_jacobi_k_, {wg}, {gx, gy, gt, a_u, a_v, b_u, b_v}, &jp, n);
      std::swap(a_u, b_u);
      std::swap(a_v, b_v);
      flush();
    }
    if (a_u != u.mem.get()) {
      batch.copy(*a_u, *u.mem, u.device_bytes());
      batch.copy(*a_v, *v.mem, v.device_bytes());
      batch.barrier();
    }
  } else {
    // K4's horn_schunck.comp, one dispatch per colour, in place.
    const float omega = p.variant == FlowVariant::sor ? static_cast<float>(p.omega) : 1.0f;
    for (int i = 0; i < p.iterations; ++i)
      for (int c = 0; c < 4; ++c) {
        const int cx = c & 1, cy = c >> 1;
        if (cx >= W || cy >= H) continue;  // a colour with no pixel
        const std::uint32_t nx = static_cast<std::uint32_t>((W - cx + 1) / 2),
                            ny = static_cast<std::uint32_t>((H - cy + 1) / 2);
        const StepPush sp{W, H, stride, c, alpha2, omega};
        batch.dispatch(hs_step_k_, {wg}, {gx, gy, gt, u.mem.get(), v.mem.get(), u.mem.get(), v.mem.get()}, &sp,
                       (nx + kSweepRun - 1) / kSweepRun * ny);
        flush();
      }
  }
  batch.submit();
}

void VulkanBackend::pyramid_magnitude(const detail::Buffer& ub, const detail::Buffer& vb, detail::Buffer* magnitude,
                                      detail::Buffer* mask, double tau) {
  const ImageBuffer &u = image(ub), &v = image(vb);
  const std::uint32_t flags = (magnitude ? 1u : 0u) | (mask ? 2u : 0u);
  // K4's horn_schunck_finish.comp; an output not asked for binds u (never written).
  const Allocation* mag = magnitude ? image(*magnitude).mem.get() : u.mem.get();
  const Allocation* msk = mask ? image(*mask).mem.get() : u.mem.get();
  const FinishPush fp{u.width, u.height, u.stride, flags, float_at_or_below(tau)};
  Batch batch(dev_);
  batch.dispatch(hs_finish_k_, {static_cast<std::int32_t>(dev_.work_group_size())},
                 {u.mem.get(), v.mem.get(), mag, msk}, &fp, static_cast<std::uint32_t>(u.stride / 4 * u.height));
  batch.submit();
}

}  // namespace daa::vulkan
