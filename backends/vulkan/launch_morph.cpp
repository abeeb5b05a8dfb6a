// backends/vulkan/launch_morph.cpp - K1 launcher (kernels/morph/morph.comp).
#include "vulkan_internal.h"

namespace daa::vulkan {

namespace {
constexpr int kRun = 16;  // pixels per invocation and row, RUN in morph.comp
constexpr int kRows = 4;  // rows per invocation, ROWS in morph.comp
struct MorphPush {
  std::int32_t width, height, stride, runs;
};
}  // namespace

// Known bug, open: for w >= 25 the maps differ from the reference on lavapipe (checked up to
// w = 24 bit for bit, w in {25, 28, 33, 64} differ; a direct O(w^2) loop variant differed
// the same way, so the cause is not the private arrays). Refused until found.
constexpr int kMaxW = 24;

void VulkanBackend::record_morph(Batch& batch, const ImageBuffer& in, ImageBuffer& bright, ImageBuffer& dark, int w) {
  if (w > kMaxW)
    throw Error(ErrorCategory::unsupported, "morph w = " + std::to_string(w) + " is above the vulkan backend's [1, " +
                                                std::to_string(kMaxW) + "] (wider windows are not verified there)");
  const MorphPush push{in.width, in.height, in.stride, in.stride / kRun * ((in.height + kRows - 1) / kRows)};
  const std::int32_t wg = static_cast<std::int32_t>(dev_.work_group_size());
  batch.dispatch(morph_k_, {wg, w, pixel_code(in.type)}, {in.mem.get(), bright.mem.get(), dark.mem.get()}, &push,
                 static_cast<std::uint32_t>(push.runs));
}

void VulkanBackend::morph(const detail::Buffer& in, detail::Buffer& bright, detail::Buffer& dark, const MorphParams& p) {
  Batch batch(dev_);
  record_morph(batch, image(in), image(bright), image(dark), p.w);
  batch.submit();
}

}  // namespace daa::vulkan
