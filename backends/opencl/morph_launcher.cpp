// backends/opencl/morph_launcher.cpp - K1 launcher: kernels/morph/morph.cl.
#include <algorithm>
#include <cstdlib>

#include "backends/opencl/launchers.h"

namespace daa::opencl {

std::string pixel_options(PixelType type) {
  switch (type) {
    case PixelType::u8: return "-DPIXEL=uchar";
    case PixelType::u16: return "-DPIXEL=ushort";
    case PixelType::f32: return "-DPIXEL=float -DPIXEL_IS_FLOAT=1";
  }
  return "";
}

void launch_morph(Runtime& rt, const ClBuffer& in, ClBuffer& bright, ClBuffer& dark, int w) {
  // Rows per work-item, per device type. CPU (PoCL): 16 rows, so the vertical register window
  // reads each input row once per column instead of 4w+1 times; issue 3 measured 27-41 ms for
  // such a shape vs 210-270 ms with one pixel per work-item (16 MP f32), and PoCL already has
  // far fewer cores than work-items. GPU: 4 rows keeps enough work-items in flight for
  // occupancy and the private window small enough to stay in registers.
  int rows = rt.device().is_cpu() ? 16 : 4;
  if (const char* e = std::getenv("DAA_OPENCL_MORPH_ROWS")) rows = std::atoi(e);
  const std::string options = pixel_options(in.type) + " -DW=" + std::to_string(w) + " -DROWS=" + std::to_string(rows);
  cl_kernel k = rt.kernel(kMorphSource, options, "morph");
  const int width = in.width, height = in.height;
  Runtime::set_args(k, in.mem, bright.mem, dark.mem, width, height);
  // Work-group: one row of columns, as wide as the kernel allows up to 128 (CPU: enough for
  // the vectoriser; GPU: a few warps/wavefronts), never more than the device reports.
  std::size_t lx = 1;
  std::size_t cap = std::min<std::size_t>({rt.kernel_work_group(k), rt.device().max_item[0], 128});
  if (const char* e = std::getenv("DAA_OPENCL_MORPH_LX")) cap = std::atoi(e);
  while (lx * 2 <= cap && lx < static_cast<std::size_t>(width)) lx *= 2;
  const std::size_t global[2] = {static_cast<std::size_t>(width), static_cast<std::size_t>((height + rows - 1) / rows)};
  const std::size_t local[2] = {lx, 1};
  rt.launch(k, 2, global, local, "morph");
}

}  // namespace daa::opencl
