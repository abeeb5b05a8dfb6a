// backends/vulkan/horn_schunck.cpp - K4 launcher (kernels/horn_schunck/*.comp).
// Two schedules of the same update: "fused" (default on GPUs) runs K iterations per dispatch in
// shared-memory tiles with halo K (Jacobi) or 4K (four-colour); "plain" runs one Jacobi
// sweep (horn_schunck_jacobi.comp, vec4 accesses) or one colour step (horn_schunck.comp) per
// dispatch. The open option k4=plain|fused picks one (the tests run both).
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "horn_schunck_push.h"
#include "vulkan_internal.h"

namespace daa::vulkan {

namespace {
struct DerivPush {
  std::int32_t width, height, stride;
};
struct FusedPush {
  std::int32_t width, height, stride;
  float alpha2, omega;
};
static_assert(sizeof(DerivPush) == 12 && sizeof(FusedPush) == 20);

constexpr int kDispatchesPerSubmit = 64;  // bounds one command buffer's length

// Default: fused on GPUs. On CPU devices plain: on lavapipe (LLVM 15, 2 shared cores,
// 16 MP u8, 8 iterations) fused took 4.8 s per Jacobi iteration against plain's 2.0 s and
// 10.5 s against 3.2 s for Gauss-Seidel: its work-group barriers and halo recomputation
// cost more there than the memory traffic they save.
bool fused_path(const Device& dev) {
  if (!dev.tuning().k4.empty()) return dev.tuning().k4 == "fused";
  return dev.properties().deviceType != VK_PHYSICAL_DEVICE_TYPE_CPU;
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
  const bool fused = fused_path(dev_);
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

  // Every image is bound whole (the host bands larger ones).
  Batch batch(dev_);
  const DerivPush dp{W, H, stride};
  batch.dispatch(hs_derivatives_k_, {wg, pixel_code(i1.type)},
                 {i1.mem.get(), i2.mem.get(), gx.get(), gy.get(), gt.get()}, &dp,
                 static_cast<std::uint32_t>(stride) / kSweepRun * static_cast<std::uint32_t>(H));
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
    for (int done = 0; done < p.iterations;) {
      const int k = std::min(k_max, p.iterations - done);
      const FusedPush fp{W, H, stride, alpha2, omega};
      batch.dispatch_groups(hs_fused_k_, {16, 8, tile, k, jacobi ? 0 : 1},
                            {gx.get(), gy.get(), gt.get(), a_u, a_v, b_u, b_v}, &fp, tiles_x, tiles_y);
      std::swap(a_u, b_u);
      std::swap(a_v, b_v);
      done += k;
      flush();
    }
  } else {
    // One Jacobi sweep (colour -1) or one colour step per dispatch.
    auto step = [&](int colour, const Allocation* in_u, const Allocation* in_v, const Allocation* out_u,
                    const Allocation* out_v) {
      const int cx = colour < 0 ? 0 : colour & 1, cy = colour < 0 ? 0 : colour >> 1;
      const std::uint32_t nx =
          colour < 0 ? static_cast<std::uint32_t>(W) : static_cast<std::uint32_t>((W - cx + 1) / 2);
      const std::uint32_t ny =
          colour < 0 ? static_cast<std::uint32_t>(H) : static_cast<std::uint32_t>((H - cy + 1) / 2);
      if (colour < 0) {
        // Jacobi: horn_schunck_jacobi.comp, blocks of 16 pixels (4 vec4) x kJacobiRows rows
        // per invocation (its header says why).
        const JacobiPush jp{W, H, stride, alpha2};
        batch.dispatch(hs_jacobi_k_, {wg}, {gx.get(), gy.get(), gt.get(), in_u, in_v, out_u, out_v}, &jp,
                       static_cast<std::uint32_t>(stride) / kSweepRun * ((ny + kJacobiRows - 1) / kJacobiRows));
        return;
      }
      const StepPush sp{W, H, stride, colour, alpha2, omega};
      batch.dispatch(hs_step_k_, {wg}, {gx.get(), gy.get(), gt.get(), in_u, in_v, out_u, out_v}, &sp,
                     (nx + kSweepRun - 1) / kSweepRun * ny);
    };
    if (jacobi) {
      for (int it = 0; it < p.iterations; ++it) {
        step(-1, a_u, a_v, b_u, b_v);
        std::swap(a_u, b_u);
        std::swap(a_v, b_v);
        flush();
      }
    } else {
      for (int it = 0; it < p.iterations; ++it)
        for (int c = 0; c < 4; ++c) {
          if ((c & 1) >= W || (c >> 1) >= H) continue;  // a colour with no pixel
          step(c, a_u, a_v, a_u, a_v);
          flush();
        }
    }
  }
  if (a_u != u.mem.get()) {
    batch.copy(*a_u, *u.mem, bytes);
    batch.copy(*a_v, *v.mem, bytes);
    batch.barrier();
  }
  if (args.magnitude || args.mask) {
    const std::uint32_t flags = (args.magnitude ? 1u : 0u) | (args.mask ? 2u : 0u);
    const FinishPush fp{W, H, stride, flags, float_at_or_below(p.tau)};
    batch.dispatch(hs_finish_k_, {wg},
                   {u.mem.get(), v.mem.get(), args.magnitude ? image(*args.magnitude).mem.get() : gx.get(),
                    args.mask ? image(*args.mask).mem.get() : gy.get()},
                   &fp, static_cast<std::uint32_t>(stride / 4 * H));
  }
  batch.submit();
}

}  // namespace daa::vulkan
