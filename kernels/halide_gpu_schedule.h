// kernels/halide_gpu_schedule.h - the GPU schedule shapes the Halide generators share
// (OpenCL, Vulkan, CUDA targets). A GPU target's stages are full-image (or full-batch)
// passes in device memory, one kernel each, with the work-group size a generator parameter:
// `gpu_tile_x` x `gpu_tile_y` work-items for 2-D image stages and `gpu_tile_x * gpu_tile_y`
// for the 1-D batch stages of K3. The default 16 x 8 = 128 work-items fits every embedded GPU
// this library targets (Mali and V3D allow 256 at most, some Mali configurations with heavy
// register use less; Adreno, PowerVR and Jetson allow more), so no launch exceeds a device's
// limit; a board with a different sweet spot passes gpu_tile_x/gpu_tile_y at build time
// (CMake cache variable DAA_HALIDE_GPU_TILE).
//
// Every split guards its tail: frames as small as 1x1 and batches of one window must not be
// rounded up to a tile (reads beyond an input buffer fail Halide's bounds checks).
#pragma once

#include <vector>

#include "Halide.h"

namespace daa_gpu {

using namespace Halide;

/// Vulkan only: every device allocation a multiple of 64 bytes. Halide 21.0.0's Vulkan
/// allocator cuts a region below the requested size when it re-uses a free region 1-63 bytes
/// larger than the request (backends/halide/README.md, "halide-vulkan"); with every request
/// a multiple of 64 bytes (the intermediates here, the images in backends/halide) every free
/// region is one too, so that never happens. The intermediates get it by computing their
/// innermost dimension over a multiple of 64 points (align_extent: up to 63 more points per
/// row, computed and never read, plus what that adds to the stages before; every producer
/// reads through a boundary condition or a clamp). 0 (nothing changed) on other targets.
inline int alloc_multiple(const Target& t) { return t.has_feature(Target::Vulkan) ? 64 : 0; }

/// A 2-D stage (x, y are its first two pure variables) as gpu_tile blocks of tx x ty.
inline void tile_2d(Stage s, const Var& x, const Var& y, int tx, int ty) {
  Var xo, yo, xi, yi;
  s.gpu_tile(x, y, xo, yo, xi, yi, tx, ty, TailStrategy::GuardWithIf);
}

/// f and all its update definitions computed at root as 2-D gpu tiles over (x, y); its x
/// extent a multiple of `align` when that is > 0 (alloc_multiple).
inline void root_2d(Func f, int tx, int ty, int align = 0) {
  const std::vector<Var> a = f.args();
  f.compute_root();
  if (align > 0) f.align_extent(a[0], align);
  tile_2d(f, a[0], a[1], tx, ty);
  for (int u = 0; u < f.num_update_definitions(); ++u) tile_2d(f.update(u), a[0], a[1], tx, ty);
}

/// One stage of a batch Func: every pure variable fused into one, split into blocks of
/// `threads` work-items (reduction variables stay serial inside a work-item).
inline void flat_1d(Stage s, const std::vector<Var>& args, int threads) {
  Var fused = args[0];
  for (std::size_t k = 1; k < args.size(); ++k) {
    Var next;
    s.fuse(fused, args[k], next);
    fused = next;
  }
  Var bo, ti;
  s.gpu_tile(fused, bo, ti, threads, TailStrategy::GuardWithIf);
}

/// f and all its update definitions computed at root, one work-item per point of f; the
/// extent of its last pure variable (K3: the candidate) a multiple of `align` when > 0.
inline void root_flat(Func f, int threads, int align = 0) {
  const std::vector<Var> a = f.args();
  f.compute_root();
  if (align > 0) f.align_extent(a.back(), align);
  flat_1d(f, a, threads);
  for (int u = 0; u < f.num_update_definitions(); ++u) flat_1d(f.update(u), a, threads);
}

}  // namespace daa_gpu
