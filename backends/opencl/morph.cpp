// backends/opencl/morph.cpp - K1 launcher: kernels/morph/morph.cl.
#include <algorithm>
#include <cstdlib>

#include "backends/opencl/launchers.h"

namespace daa::opencl {

std::string pixel_options(PixelType type) {
  switch (type) {
    case PixelType::u8:
      return "-DPIXEL=uchar";
    case PixelType::u16:
      return "-DPIXEL=ushort";
    case PixelType::f32:
      return "-DPIXEL=float -DPIXEL_IS_FLOAT=1";
  }
  return "";
}

namespace {

enum class K1Path { local, registers, vector };

// The K1 schedule per device type. GPUs and accelerators: local-memory tiles with halos
// (global memory is the bottleneck, local memory is on-chip). CPUs (PoCL): local memory is
// ordinary cached memory there, so staging through it only adds a copy and barriers; the
// vector path (16 pixels per work-item as one vector). The option k1 = local | register |
// vector forces one (a declared variant, so PoCL checks every kernel).
K1Path k1_path(const Runtime& rt) {
  const std::string& v = rt.tuning().k1;
  if (v == "local") return K1Path::local;
  if (v == "register") return K1Path::registers;
  if (v == "vector") return K1Path::vector;
  return rt.device().is_cpu() ? K1Path::vector : K1Path::local;
}

const char* vector_type(PixelType t) {
  switch (t) {
    case PixelType::u8:
      return "uchar16";
    case PixelType::u16:
      return "ushort16";
    case PixelType::f32:
      return "float16";
  }
  return "";
}

// 16 pixels of 8 rows per work-item (rows: the vertical register window), 16 work-items a
// group. Measured on PoCL, 16 MP u8, w = 2, loaded 2-core machine, OpenCV CPU in the same run:
// rows 4 / 8 / 16 -> 0.27 / 0.23 / 0.27 x OpenCV's time (8 also compiles in a third of 16's
// time); groups of 4 / 16 / 64 -> 0.18 / 0.18 / 0.39 x.
void launch_morph_vector(Runtime& rt, const ClBuffer& in, ClBuffer& bright, ClBuffer& dark, int w) {
  const int rows = rt.tuning().k1_rows > 0 ? rt.tuning().k1_rows : 8;
  const std::string options = pixel_options(in.type) + " -DW=" + std::to_string(w) + " -DROWS=" + std::to_string(rows) +
                              " -DVEC_T=" + vector_type(in.type);
  cl_kernel k = rt.kernel(kMorphSource, options, "morph_vec");
  Runtime::set_args(k, in.mem, bright.mem, dark.mem, in.width, in.height);
  const std::size_t gx = static_cast<std::size_t>((in.width + 15) / 16);
  std::size_t lx = 1;
  std::size_t cap = std::min<std::size_t>({rt.kernel_work_group(k), rt.device().max_item[0], 16});
  if (rt.tuning().k1_group > 0) cap = static_cast<std::size_t>(rt.tuning().k1_group);
  while (lx * 2 <= cap && lx < gx) lx *= 2;
  const std::size_t global[2] = {gx, static_cast<std::size_t>((in.height + rows - 1) / rows)};
  const std::size_t local[2] = {lx, 1};
  rt.launch(k, 2, global, local, "morph_vec");
}

std::size_t pow2_at_most(std::size_t cap) {
  std::size_t n = 1;
  while (n * 2 <= cap) n *= 2;
  return n;
}

// The local-memory tile kernel with the largest tile the device allows: the work-group is the
// tile (at most 32 x 8 = 256 work-items, within CL_DEVICE_MAX_WORK_ITEM_SIZES and the kernel's
// own CL_KERNEL_WORK_GROUP_SIZE), and its two halo'd strips must fit local memory. Returns
// false (use the register path) when not even an 8 x 1 tile fits, e.g. a huge w.
bool launch_morph_local(Runtime& rt, const ClBuffer& in, ClBuffer& bright, ClBuffer& dark, int w) {
  const DeviceDesc& d = rt.device();
  const std::size_t ps = pixel_size(in.type), local_mem = static_cast<std::size_t>(d.local_mem);
  std::size_t tx = pow2_at_most(std::min<std::size_t>({32, d.max_item[0], d.max_work_group}));
  std::size_t ty =
      pow2_at_most(std::min<std::size_t>({8, d.max_item[1], std::max<std::size_t>(1, d.max_work_group / tx)}));
  auto bytes = [&](std::size_t x, std::size_t y) { return ps * (y * (x + 4 * w) + (y + 4 * w) * x); };
  while (bytes(tx, ty) + 256 > local_mem && (tx > 8 || ty > 1)) (ty > 1 ? ty : tx) /= 2;
  if (bytes(tx, ty) + 256 > local_mem) return false;
  for (;;) {
    const std::string options = pixel_options(in.type) + " -DW=" + std::to_string(w) +
                                " -DTILE_W=" + std::to_string(tx) + " -DTILE_H=" + std::to_string(ty);
    cl_kernel k = rt.kernel(kMorphSource, options, "morph_local");
    if (rt.kernel_work_group(k) < tx * ty) {  // the compiled kernel allows less: a smaller tile
      if (ty > 1)
        ty /= 2;
      else if (tx > 1)
        tx /= 2;
      else
        return false;
      continue;
    }
    Runtime::set_args(k, in.mem, bright.mem, dark.mem, in.width, in.height);
    const std::size_t global[2] = {static_cast<std::size_t>(in.width), static_cast<std::size_t>(in.height)};
    const std::size_t local[2] = {tx, ty};
    rt.launch(k, 2, global, local, "morph_local");
    return true;
  }
}

}  // namespace

void launch_morph(Runtime& rt, const ClBuffer& in, ClBuffer& bright, ClBuffer& dark, int w) {
  const K1Path path = k1_path(rt);
  if (path == K1Path::local && launch_morph_local(rt, in, bright, dark, w)) return;
  if (path == K1Path::vector) {
    launch_morph_vector(rt, in, bright, dark, w);
    return;
  }
  // The scalar register window: the fallback (a GPU whose local memory cannot hold a tile) and
  // the previous CPU default (16 MP u8 ~15x slower than the vector path on PoCL, same run).
  // Rows per work-item, per device type. CPU (PoCL): 16 rows, so the vertical register window
  // reads each input row once per column instead of 4w+1 times; issue 3 measured 27-41 ms for
  // such a shape vs 210-270 ms with one pixel per work-item (16 MP f32), and PoCL already has
  // far fewer cores than work-items. GPU: 4 rows keeps enough work-items in flight for
  // occupancy and the private window small enough to stay in registers.
  int rows = rt.device().is_cpu() ? 16 : 4;
  if (rt.tuning().k1_rows > 0) rows = rt.tuning().k1_rows;
  const std::string options = pixel_options(in.type) + " -DW=" + std::to_string(w) + " -DROWS=" + std::to_string(rows);
  cl_kernel k = rt.kernel(kMorphSource, options, "morph");
  const int width = in.width, height = in.height;
  Runtime::set_args(k, in.mem, bright.mem, dark.mem, width, height);
  // Work-group: one row of columns, as wide as the kernel allows up to 128 (CPU: enough for
  // the vectoriser; GPU: a few warps/wavefronts), never more than the device reports.
  std::size_t lx = 1;
  std::size_t cap = std::min<std::size_t>({rt.kernel_work_group(k), rt.device().max_item[0], 128});
  if (rt.tuning().k1_group > 0) cap = static_cast<std::size_t>(rt.tuning().k1_group);
  while (lx * 2 <= cap && lx < static_cast<std::size_t>(width)) lx *= 2;
  const std::size_t global[2] = {static_cast<std::size_t>(width), static_cast<std::size_t>((height + rows - 1) / rows)};
  const std::size_t local[2] = {lx, 1};
  rt.launch(k, 2, global, local, "morph");
}

}  // namespace daa::opencl
