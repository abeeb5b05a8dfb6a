// backends/opencl/horn_schunck.cpp - K4 launcher: kernels/horn_schunck/horn_schunck.cl.
//
// Plain path: one launch per Jacobi sweep, or four per four-colour sweep (one per colour).
// Fused path (temporal blocking, SPEC "Tiles"): each launch runs `fuse` sweeps per tile in local
// memory with a halo of fuse (Jacobi) or 4 * fuse (four-colour) pixels, ping-ponging between
// (u, v) and a second pair so neighbouring tiles read this launch's input.
#include <algorithm>
#include <cstdlib>

#include "backends/opencl/launchers.h"

namespace daa::opencl {
namespace {

std::size_t pow2_at_most(std::size_t cap) {
  std::size_t n = 1;
  while (n * 2 <= cap) n *= 2;
  return n;
}

// An odd number of ping-pong launches leaves the flow in (u2, v2): copy it into (u, v).
void copy_back(Runtime& rt, const DeviceMemory& u2, const DeviceMemory& v2, ClBuffer& u, ClBuffer& v, std::size_t n) {
  for (auto [from, to] : {std::pair{u2.get(), u.mem.get()}, std::pair{v2.get(), v.mem.get()}})
    check(rt.transfer([&, from = from, to = to] {
      return clEnqueueCopyBuffer(rt.queue(), from, to, 0, 0, n * sizeof(float), 0, nullptr, nullptr);
    }),
          "clEnqueueCopyBuffer");
}

}  // namespace

int k4_fuse(const Runtime& rt, FlowVariant variant) {
  if (rt.tuning().k4_fuse > 0) return rt.tuning().k4_fuse;
  const bool cpu = rt.device().is_cpu();
  // CPU (PoCL): local memory is ordinary cached memory and the work-group loops around the
  // fused tile's barriers vectorise worse than the plain kernels, so the plain path wins there
  // (16 MP u8, 16 sweeps, loaded 2-core machine: jacobi plain 56 vs fused 26 Mpx-it/s).
  if (cpu) return 1;
  // GPU: Jacobi's halo grows by 1 per fused sweep, four-colour's by 4: fuse Jacobi deeper.
  return variant == FlowVariant::jacobi ? 8 : 2;
}

void launch_horn_schunck(Runtime& rt, const ClBuffer& i1, const ClBuffer& i2, ClBuffer& u, ClBuffer& v,
                         const detail::FlowArgs& args, int fuse, detail::MemoryCounter& memory) {
  const int w = i1.width, h = i1.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  const FlowParams& p = args.params;
  const bool colour = p.variant != FlowVariant::jacobi;
  const float alpha2 = static_cast<float>(p.alpha * p.alpha);
  const float omega = p.variant == FlowVariant::sor ? static_cast<float>(p.omega) : 1.0f;
  std::string options = frame_options(i1.type);
  if (p.variant == FlowVariant::sor) options += " -DSOR=1";

  const std::size_t fbytes = n * sizeof(float);
  DeviceMemory ix = rt.image_memory(fbytes, memory, "a K4 derivative buffer"),
               iy = rt.image_memory(fbytes, memory, "a K4 derivative buffer"),
               it = rt.image_memory(fbytes, memory, "a K4 derivative buffer");
  const std::size_t g2[2] = {static_cast<std::size_t>(w), static_cast<std::size_t>(h)};
  auto local2 = [&](cl_kernel k, std::size_t gx) {
    std::size_t lx = 1;
    const std::size_t cap = std::min<std::size_t>({rt.kernel_work_group(k), rt.device().max_item[0], 64});
    while (lx * 2 <= cap && lx < gx) lx *= 2;
    return lx;
  };
  {
    cl_kernel k = rt.kernel(kHornSchunckSource, options, "hs_derivatives");
    Runtime::set_args(k, i1.mem, i2.mem, w, h, ix, iy, it);
    const std::size_t l[2] = {local2(k, g2[0]), 1};
    rt.launch(k, 2, g2, l, "hs_derivatives");
  }

  // Fusion depth and tile: the region (tile + 2 halo)^2 of 7 (Jacobi) or 5 arrays must fit in
  // local memory (32-64 KiB on GPUs, 2 MiB on PoCL). Shrink the tile, then the depth.
  const std::size_t arrays = colour ? 5 : 7;
  const std::size_t local_mem = static_cast<std::size_t>(rt.device().local_mem);
  int tile = 0;
  if (fuse > 1 && p.iterations > 1) {
    fuse = std::min(fuse, p.iterations);
    for (; fuse > 1 && tile == 0; --fuse) {
      const int halo = colour ? 4 * fuse : fuse;
      for (int t : {64, 32, 16, 8}) {
        // Tiles much smaller than the halo recompute more than they save.
        if (t < halo) break;
        const std::size_t region = static_cast<std::size_t>(t + 2 * halo) * (t + 2 * halo);
        if (arrays * region * sizeof(float) + 1024 <= local_mem) {
          tile = t;
          break;
        }
      }
      if (tile) break;
    }
  }

  if (tile == 0) {
    // Plain path.
    if (!colour) {
      DeviceMemory u2 = rt.image_memory(fbytes, memory, "a K4 flow buffer"),
                   v2 = rt.image_memory(fbytes, memory, "a K4 flow buffer");
      cl_kernel k = rt.kernel(kHornSchunckSource, options, "hs_jacobi");
      const std::size_t l[2] = {local2(k, g2[0]), 1};
      for (int i = 0; i < p.iterations; ++i) {
        if (i % 2 == 0)
          Runtime::set_args(k, u.mem, v.mem, u2, v2, ix, iy, it, w, h, alpha2);
        else
          Runtime::set_args(k, u2, v2, u.mem, v.mem, ix, iy, it, w, h, alpha2);
        rt.launch(k, 2, g2, l, "hs_jacobi");
      }
      if (p.iterations % 2 == 1) {
        copy_back(rt, u2, v2, u, v, n);
      }
    } else {
      cl_kernel k = rt.kernel(kHornSchunckSource, options, "hs_colour");
      const std::size_t gc[2] = {static_cast<std::size_t>((w + 1) / 2), static_cast<std::size_t>((h + 1) / 2)};
      const std::size_t l[2] = {local2(k, gc[0]), 1};
      for (int i = 0; i < p.iterations; ++i)
        for (cl_int c = 0; c < 4; ++c) {
          Runtime::set_args(k, u.mem, v.mem, ix, iy, it, w, h, alpha2, omega, c);
          rt.launch(k, 2, gc, l, "hs_colour");
        }
    }
  } else {
    // Fused path.
    const int halo = colour ? 4 * fuse : fuse;
    const std::string fused_options = options + " -DHALO=" + std::to_string(halo) +
                                      " -DTILE_W=" + std::to_string(tile) + " -DTILE_H=" + std::to_string(tile);
    cl_kernel k = rt.kernel(kHornSchunckSource, fused_options, colour ? "hs_colour_fused" : "hs_jacobi_fused");
    DeviceMemory u2 = rt.image_memory(fbytes, memory, "a K4 flow buffer"),
                 v2 = rt.image_memory(fbytes, memory, "a K4 flow buffer");
    // One work-group per tile; its size from the kernel's limit (the loops cover any size).
    // One 2-D work-group per tile, rows of 16 (a CPU vector of f32, half a warp), as many rows
    // as the kernel's limit allows up to 16; the loops cover any region with any group size.
    const std::size_t wg = pow2_at_most(std::min<std::size_t>(rt.kernel_work_group(k), 256));
    const std::size_t lsx = std::min<std::size_t>({16, wg, rt.device().max_item[0]});
    const std::size_t lsy = std::min<std::size_t>({wg / lsx, rt.device().max_item[1], 16});
    const std::size_t tiles_x = static_cast<std::size_t>((w + tile - 1) / tile), tiles_y = (h + tile - 1) / tile;
    const std::size_t g[2] = {tiles_x * lsx, tiles_y * lsy}, l[2] = {lsx, lsy};
    int launches = 0;
    for (int done = 0; done < p.iterations; ++launches) {
      const cl_int iters = std::min(fuse, p.iterations - done);
      const bool even = launches % 2 == 0;
      const DeviceMemory& su = even ? u.mem : u2;
      const DeviceMemory& sv = even ? v.mem : v2;
      const DeviceMemory& du = even ? u2 : u.mem;
      const DeviceMemory& dv = even ? v2 : v.mem;
      if (colour)
        Runtime::set_args(k, su, sv, du, dv, ix, iy, it, w, h, alpha2, omega, iters);
      else
        Runtime::set_args(k, su, sv, du, dv, ix, iy, it, w, h, alpha2, iters);
      rt.launch(k, 2, g, l, colour ? "hs_colour_fused" : "hs_jacobi_fused");
      done += iters;
    }
    if (launches % 2 == 1) {
      copy_back(rt, u2, v2, u, v, n);
    }
    rt.finish();  // u2, v2 are released on return
  }

  if (args.magnitude || args.mask) {
    cl_kernel k = rt.kernel(kHornSchunckSource, options, "hs_magnitude");
    const cl_mem mag = args.magnitude ? cl(*args.magnitude).mem.get() : nullptr;
    const cl_mem mask = args.mask ? cl(*args.mask).mem.get() : nullptr;
    const cl_int want_mag = args.magnitude ? 1 : 0, want_mask = args.mask ? 1 : 0, count = static_cast<cl_int>(n);
    Runtime::set_args(k, u.mem, v.mem, mag, mask, want_mag, want_mask, static_cast<float>(p.tau), count);
    const std::size_t g1[1] = {n}, l1[1] = {local2(k, n)};
    rt.launch(k, 1, g1, l1, "hs_magnitude");
  }
  rt.finish();  // ix, iy, it (and the plain path's u2, v2) are released on return
}

}  // namespace daa::opencl
