// backends/vulkan/launch_select.cpp - K2 launcher (kernels/select/select.comp): the device
// thresholds, suppresses and compacts; the host sorts the short list into SPEC order.
#include <algorithm>
#include <cstring>

#include "vulkan_internal.h"

namespace daa::vulkan {

namespace {
struct SelectPush {
  std::int32_t width, height, stride, radius;
  float threshold_f32;
  std::int32_t threshold_int;
  std::uint32_t capacity;
};
static_assert(sizeof(SelectPush) == 28);
}  // namespace

std::uint32_t VulkanBackend::select_capacity(int width, int height, int radius) {
  const std::uint64_t q1 = static_cast<std::uint64_t>(radius) + 1;
  return static_cast<std::uint32_t>(((width + q1 - 1) / q1) * ((height + q1 - 1) / q1));
}

void VulkanBackend::record_select(Batch& batch, const ImageBuffer& response, const ImageBuffer* mask,
                                  const detail::SelectArgs& args, const Allocation& out, std::uint32_t capacity) {
  // Integer maps compare R > k with R <= 65535: clamping k to [-1, 65536] keeps every
  // comparison's outcome and lets the shader compare in float exactly.
  const std::int64_t t = std::clamp<std::int64_t>(args.threshold_int, -1, 65536);
  const SelectPush push{response.width, response.height, response.stride, args.radius, args.threshold_f32,
                        static_cast<std::int32_t>(t), capacity};
  const std::int32_t wg = static_cast<std::int32_t>(dev_.work_group_size());
  batch.fill(out, 8, 0);
  batch.barrier();
  // Without a mask the response buffer stands in for binding 1, which the shader skips.
  batch.dispatch(select_k_, {wg, pixel_code(response.type), mask ? 1 : 0},
                 {response.mem.get(), mask ? mask->mem.get() : response.mem.get(), &out}, &push,
                 static_cast<std::uint32_t>(response.stride / kRowAlign) * static_cast<std::uint32_t>(response.height));
}

std::vector<detail::RawCandidate> VulkanBackend::finish_select(const std::uint32_t* items, std::uint32_t count,
                                                               int width, PixelType type, int max_count) {
  std::vector<detail::RawCandidate> out(count);
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::uint32_t id = items[2 * i];
    float r;
    std::memcpy(&r, &items[2 * i + 1], sizeof r);
    out[i] = {static_cast<int>(id % static_cast<std::uint32_t>(width)), static_cast<int>(id / static_cast<std::uint32_t>(width)),
              static_cast<double>(r)};
  }
  (void)type;  // u8/u16 responses arrive as exact float integers, f32 as themselves
  // SPEC order: R descending, then y, then x: a total order, so the list is deterministic.
  auto before = [](const detail::RawCandidate& l, const detail::RawCandidate& r) {
    if (l.response != r.response) return l.response > r.response;
    if (l.y != r.y) return l.y < r.y;
    return l.x < r.x;
  };
  if (out.size() > static_cast<std::size_t>(max_count)) {
    std::partial_sort(out.begin(), out.begin() + max_count, out.end(), before);
    out.resize(max_count);
  } else {
    std::sort(out.begin(), out.end(), before);
  }
  return out;
}

std::vector<detail::RawCandidate> VulkanBackend::select(const detail::Buffer& response, const detail::Buffer* mask,
                                                        const detail::SelectArgs& args) {
  const ImageBuffer& r = image(response);
  const std::uint32_t capacity = select_capacity(r.width, r.height, args.radius);
  const std::size_t bytes = 8 + 8 * static_cast<std::size_t>(capacity);
  if (!select_out_ || select_out_->size < bytes) {
    select_out_.reset();
    select_out_ = dev_.allocate(bytes);
  }
  Batch batch(dev_);
  record_select(batch, r, mask ? &image(*mask) : nullptr, args, *select_out_, capacity);
  batch.submit();
  std::uint32_t head[2];
  read(*select_out_, sizeof head, head);
  if (head[0] > capacity)
    throw Error(ErrorCategory::device, "vulkan: K2 found " + std::to_string(head[0]) +
                                           " candidates, above the proven bound " + std::to_string(capacity));
  std::vector<std::uint32_t> all(2 + 2 * static_cast<std::size_t>(head[0]));
  read(*select_out_, all.size() * 4, all.data());
  return finish_select(all.data() + 2, head[0], r.width, r.type, args.max_count);
}

}  // namespace daa::vulkan
