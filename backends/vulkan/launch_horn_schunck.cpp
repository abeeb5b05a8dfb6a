// backends/vulkan/launch_horn_schunck.cpp - K4 launcher (kernels/horn_schunck/*.comp).
// Two schedules of the same update: "fused" (default on GPUs) runs K iterations per dispatch in
// shared-memory tiles with halo K (Jacobi) or 4K (four-colour); "plain" runs one Jacobi
// sweep or one colour step per dispatch. DAA_VULKAN_HS_PATH=plain|fused picks one (the
// tests compare them).
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "vulkan_internal.h"

namespace daa::vulkan {

namespace {
struct DerivPush {
  std::int32_t width, height, stride, pad;
};
struct StepPush {
  std::int32_t width, height, stride, colour;
  float alpha2, omega;
};
struct FusedPush {
  std::int32_t width, height, stride;
  float alpha2, omega;
  std::int32_t pad0, pad1;
};
struct FinishPush {
  std::int32_t width, height, stride;
  std::uint32_t flags;
  float tau;
};
static_assert(sizeof(FinishPush) == 20 && sizeof(FusedPush) == 28 && sizeof(StepPush) == 24);

constexpr int kDispatchesPerSubmit = 64;  // bounds one command buffer's length
constexpr std::uint32_t kRun = 16;         // RUN in horn_schunck.comp

// Default: fused on GPUs. On CPU devices plain: on lavapipe (LLVM 15, 2 shared cores,
// 16 MP u8, 8 iterations) fused took 4.8 s per Jacobi iteration against plain's 2.0 s and
// 10.5 s against 3.2 s for Gauss-Seidel: its work-group barriers and halo recomputation
// cost more there than the memory traffic they save.
bool fused_path(bool cpu_device) {
  const char* p = std::getenv("DAA_VULKAN_HS_PATH");
  if (!p || !*p) return !cpu_device;
  if (std::strcmp(p, "fused") == 0) return true;
  if (std::strcmp(p, "plain") == 0) return false;
  throw Error(ErrorCategory::invalid_argument,
              std::string("DAA_VULKAN_HS_PATH = '") + p + "' is unknown (plain, fused)");
}

// The largest float <= t, so that (float m > it) equals (m > t) compared in double.
float float_at_or_below(double t) {
  float f = static_cast<float>(t);
  if (static_cast<double>(f) > t) f = std::nextafter(f, -INFINITY);
  return f;
}
}  // namespace

void VulkanBackend::horn_schunck(const detail::Buffer& i1b, const detail::Buffer& i2b, detail::Buffer& ub,
                                 detail::Buffer& vb, const detail::FlowArgs& args) {
  const FlowParams& p = args.params;
  if (p.variant == FlowVariant::gauss_seidel_lex)
    throw Error(ErrorCategory::unsupported,
                "variant = gauss_seidel_lex runs on the reference backend only (raster order is sequential)");
  const bool fused = fused_path(dev_.properties().deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU);
  const ImageBuffer &i1 = image(i1b), &i2 = image(i2b);
  ImageBuffer &u = image(ub), &v = image(vb);
  const int W = i1.width, H = i1.height, stride = u.stride;
  const std::size_t bytes = u.device_bytes();
  auto gx = dev_.allocate(bytes), gy = dev_.allocate(bytes), gt = dev_.allocate(bytes);
  std::unique_ptr<Allocation> u2, v2;
  const bool jacobi = p.variant == FlowVariant::jacobi;
  if (jacobi || fused) {
    u2 = dev_.allocate(bytes);
    v2 = dev_.allocate(bytes);
  }
  const float alpha2 = static_cast<float>(p.alpha * p.alpha);
  const float omega = p.variant == FlowVariant::sor ? static_cast<float>(p.omega) : 1.0f;
  const std::int32_t wg = static_cast<std::int32_t>(dev_.work_group_size());
  const std::uint32_t pixels = static_cast<std::uint32_t>(W) * static_cast<std::uint32_t>(H);

  Batch batch(dev_);
  const DerivPush dp{W, H, stride, 0};
  batch.dispatch(hs_derivatives_k_, {wg, pixel_code(i1.type)}, {i1.mem.get(), i2.mem.get(), gx.get(), gy.get(), gt.get()},
                 &dp, pixels);
  batch.barrier();

  // (a_u, a_v) hold the current flow, (b_u, b_v) receive the next one where a schedule
  // ping-pongs; the result ends in u, v.
  const Allocation *a_u = u.mem.get(), *a_v = v.mem.get(), *b_u = u2.get(), *b_v = v2.get();
  int dispatches = 0;
  auto flush = [&] {
    batch.barrier();
    if (++dispatches % kDispatchesPerSubmit == 0) batch.submit();
  };

  if (fused) {
    // Tile and fusion depth from the shared-memory limit: 4 (Jacobi) or 2 (colour) float
    // arrays of R x R with R = TILE + 2 * HALO.
    const int arrays = jacobi ? 4 : 2, per_iter = jacobi ? 1 : 4;
    const int r_max = static_cast<int>(std::sqrt(dev_.properties().limits.maxComputeSharedMemorySize / (4.0 * arrays)));
    const int tile = std::min(32, std::max(8, (r_max - 2 * per_iter) / 8 * 8));
    const int k_max = std::clamp((r_max - tile) / (2 * per_iter), 1, 8);
    const std::uint32_t tiles_x = static_cast<std::uint32_t>((W + tile - 1) / tile);
    const std::uint32_t tiles_y = static_cast<std::uint32_t>((H + tile - 1) / tile);
    const FusedPush fp{W, H, stride, alpha2, omega, 0, 0};
    for (int done = 0; done < p.iterations;) {
      const int k = std::min(k_max, p.iterations - done);
      batch.dispatch_groups(hs_fused_k_, {16, 8, tile, k, jacobi ? 0 : 1},
                            {gx.get(), gy.get(), gt.get(), a_u, a_v, b_u, b_v}, &fp, tiles_x, tiles_y);
      std::swap(a_u, b_u);
      std::swap(a_v, b_v);
      done += k;
      flush();
    }
  } else if (jacobi) {
    const StepPush sp{W, H, stride, -1, alpha2, omega};
    const std::uint32_t runs = static_cast<std::uint32_t>((W + kRun - 1) / kRun) * static_cast<std::uint32_t>(H);
    for (int it = 0; it < p.iterations; ++it) {
      batch.dispatch(hs_step_k_, {wg}, {gx.get(), gy.get(), gt.get(), a_u, a_v, b_u, b_v}, &sp, runs);
      std::swap(a_u, b_u);
      std::swap(a_v, b_v);
      flush();
    }
  } else {
    for (int it = 0; it < p.iterations; ++it)
      for (int c = 0; c < 4; ++c) {
        const int cx = c & 1, cy = c >> 1;
        const std::uint32_t nx = static_cast<std::uint32_t>((W - cx + 1) / 2);
        const std::uint32_t n = (nx + kRun - 1) / kRun * static_cast<std::uint32_t>((H - cy + 1) / 2);
        if (n == 0) continue;
        const StepPush sp{W, H, stride, c, alpha2, omega};
        batch.dispatch(hs_step_k_, {wg}, {gx.get(), gy.get(), gt.get(), a_u, a_v, a_u, a_v}, &sp, n);
        flush();
      }
  }
  if (a_u != u.mem.get()) {
    batch.copy(*a_u, *u.mem, bytes);
    batch.copy(*a_v, *v.mem, bytes);
    batch.barrier();
  }
  if (args.magnitude || args.mask) {
    const FinishPush fp{W, H, stride, (args.magnitude ? 1u : 0u) | (args.mask ? 2u : 0u), float_at_or_below(p.tau)};
    const Allocation* mag = args.magnitude ? image(*args.magnitude).mem.get() : gx.get();
    const Allocation* mask = args.mask ? image(*args.mask).mem.get() : gy.get();
    batch.dispatch(hs_finish_k_, {wg}, {u.mem.get(), v.mem.get(), mag, mask}, &fp,
                   static_cast<std::uint32_t>(stride / 4 * H));
  }
  batch.submit();
}

}  // namespace daa::vulkan
