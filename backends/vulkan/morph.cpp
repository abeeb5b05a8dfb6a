// backends/vulkan/morph.cpp - K1 launcher (kernels/morph/morph.comp).
#include <algorithm>
#include <cstdlib>

#include "bands.h"

namespace daa::vulkan {

namespace {
constexpr int kRun = 16;  // pixels per invocation and row, RUN in morph.comp
constexpr int kRows = 4;  // rows per invocation, ROWS in morph.comp
struct MorphPush {
  std::int32_t width, height, stride, runs, y_first, in_origin, out_origin;
};
static_assert(sizeof(MorphPush) == 28);

// Windows up to kDirectMax are eroded directly (fastest for small w), wider ones by van
// Herk/Gil-Werman: the direct form's ~64 w^2 loop iterations per invocation reach llvmpipe's
// per-invocation limit of 65535 at w = 25, after which lavapipe silently ends the loops
// (see morph.comp). The option k1_direct_max = N moves the switch (tests run both forms on
// the same w); at most 24, the widest the direct form completes on lavapipe.
constexpr int kDirectMax = 8;

int direct_max(const Device& dev) { return dev.tuning().k1_direct_max < 0 ? kDirectMax : dev.tuning().k1_direct_max; }
}  // namespace

void VulkanBackend::record_morph(Batch& batch, const ImageBuffer& in, ImageBuffer& bright, ImageBuffer& dark, int w) {
  const std::int32_t wg = static_cast<std::int32_t>(dev_.work_group_size());
  // Bands of whole row blocks; each reads 2w rows above and below (clamped at the image).
  for (auto [y0, y1] : plan_bands(dev_, in.height, row_bytes(in), 2 * w, 2 * w, kRows, "morph")) {
    const RowsBinding src = bind_rows(dev_, in, y0 - 2 * w, y1 + 2 * w);
    const RowsBinding b = bind_rows(dev_, bright, y0, y1), d = bind_rows(dev_, dark, y0, y1);
    const MorphPush push{in.width, in.height,  in.stride, in.stride / kRun * ((y1 - y0 + kRows - 1) / kRows),
                         y0,       src.origin, b.origin};
    batch.dispatch(morph_k_, {wg, w, pixel_code(in.type), direct_max(dev_)}, {src.binding, b.binding, d.binding}, &push,
                   static_cast<std::uint32_t>(push.runs));
  }
}

void VulkanBackend::morph(const detail::Buffer& in, detail::Buffer& bright, detail::Buffer& dark,
                          const MorphParams& p) {
  Batch batch(dev_);
  record_morph(batch, image(in), image(bright), image(dark), p.w);
  batch.submit();
}

}  // namespace daa::vulkan
