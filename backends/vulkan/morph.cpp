// backends/vulkan/morph.cpp - K1 launcher (kernels/morph/morph.comp).
#include <algorithm>
#include <cstdlib>

#include "vulkan_internal.h"

namespace daa::vulkan {

namespace {
constexpr int kRun = 16;  // pixels per invocation and row, RUN in morph.comp
constexpr int kRows = 4;  // rows per invocation, ROWS in morph.comp
struct MorphPush {
  std::int32_t width, height, stride, runs;
};
static_assert(sizeof(MorphPush) == 16);

// Windows up to kDirectMax are eroded directly (fastest for small w), wider ones by van
// Herk/Gil-Werman: the direct form's ~64 w^2 loop iterations per invocation reach llvmpipe's
// per-invocation limit of 65535 at w = 25, after which lavapipe silently ends the loops
// (see morph.comp). The option k1_direct_max = N moves the switch (tests run both forms on
// the same w); at most 24, the widest the direct form completes on lavapipe.
constexpr int kDirectMax = 8;

int direct_max(const Device& dev) { return dev.tuning().k1_direct_max < 0 ? kDirectMax : dev.tuning().k1_direct_max; }
}  // namespace

void VulkanBackend::morph(const detail::Buffer& inb, detail::Buffer& brightb, detail::Buffer& darkb,
                          const MorphParams& p) {
  const ImageBuffer &in = image(inb), &bright = image(brightb), &dark = image(darkb);
  const std::int32_t wg = static_cast<std::int32_t>(dev_.work_group_size());
  const MorphPush push{in.width, in.height, in.stride, in.stride / kRun * ((in.height + kRows - 1) / kRows)};
  Batch batch(dev_);
  batch.dispatch(morph_k_, {wg, p.w, pixel_code(in.type), direct_max(dev_)},
                 {in.mem.get(), bright.mem.get(), dark.mem.get()}, &push, static_cast<std::uint32_t>(push.runs));
  batch.submit();
}

}  // namespace daa::vulkan
