// backends/vulkan/select.cpp - K2 launcher (kernels/select/select.comp): the device
// thresholds, suppresses and compacts; the host sorts the short list into SPEC order.
#include <algorithm>
#include <cstring>

#include "bands.h"

namespace daa::vulkan {

namespace {
struct SelectPush {
  std::int32_t width, height, stride, radius;
  float threshold_f32;
  std::int32_t threshold_int;
  std::uint32_t capacity;
  std::int32_t y_first, rows, resp_origin, mask_origin;
};
static_assert(sizeof(SelectPush) == 44);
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
  const std::int32_t wg = static_cast<std::int32_t>(dev_.work_group_size());
  // The list is bound whole: 8 bytes per possible candidate, ceil(W/(q+1)) ceil(H/(q+1)).
  if (8 + 8 * static_cast<VkDeviceSize>(capacity) > dev_.max_range())
    throw Error(ErrorCategory::unsupported, "vulkan: K2's candidate list for radius " + std::to_string(args.radius) +
                                                " on " + std::to_string(response.width) + "x" +
                                                std::to_string(response.height) + " (" + std::to_string(capacity) +
                                                " entries) exceeds the descriptor range " +
                                                std::to_string(dev_.max_range()) + "; use a larger radius");
  batch.fill(out, 8, 0);
  batch.barrier();
  // Bands of rows; each reads q rows above and below of the response, its own of the mask.
  // All bands append to the one list.
  const int q = args.radius;
  // Pixels per invocation (select.comp's RUN): 16 while a run's full window scans, at most
  // 8 (the 3x3 ring's survivors are never neighbours) of (2q+1) (ceil((2q+1)/P) + 2) loop
  // iterations each (rows of uvec4 of P = 16, 8, 4 pixels for u8, u16, f32), stay under
  // llvmpipe's 65535 per invocation (q <= 162, 116, 83); else 1, whose scan runs
  // (2q+1) (ceil((2q+1)/8) + 1) + 12 (q = 256: 34k).
  const long long side = 2LL * q + 1, per_vec = 16 / static_cast<long long>(pixel_size(response.type));
  const long long scan16 = side * ((side + per_vec - 1) / per_vec + 2);
  const int run = 8 * scan16 <= 60000 ? 16 : 1;
  const auto bands = plan_bands(dev_, response.height, row_bytes(response), q, q, 1, "select");
  for (auto [y0, y1] : bands) {
    if (y0 > 0) batch.barrier();  // bands share the list's counter
    const RowsBinding r = bind_rows(dev_, response, y0 - q, y1 + q);
    // Without a mask the response stands in for binding 1, which the shader skips.
    const RowsBinding m = mask ? bind_rows(dev_, *mask, y0, y1) : r;
    const SelectPush push{response.width,
                          response.height,
                          response.stride,
                          q,
                          args.threshold_f32,
                          static_cast<std::int32_t>(t),
                          capacity,
                          y0,
                          y1 - y0,
                          r.origin,
                          m.origin};
    batch.dispatch(select_k_, {wg, pixel_code(response.type), mask ? 1 : 0, run}, {r.binding, m.binding, &out}, &push,
                   static_cast<std::uint32_t>(response.stride / run) * static_cast<std::uint32_t>(y1 - y0));
  }
}

std::vector<detail::RawCandidate> VulkanBackend::finish_select(const std::uint32_t* items, std::uint32_t count,
                                                               int width, PixelType type, int max_count) {
  std::vector<detail::RawCandidate> out(count);
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::uint32_t id = items[2 * i];
    float r;
    std::memcpy(&r, &items[2 * i + 1], sizeof r);
    out[i] = {static_cast<int>(id % static_cast<std::uint32_t>(width)),
              static_cast<int>(id / static_cast<std::uint32_t>(width)), static_cast<double>(r)};
  }
  (void)type;  // u8/u16 responses arrive as exact float integers, f32 as themselves
  detail::spec_order(out, max_count);
  return out;
}

void VulkanBackend::reserve_select(int width, int rows, int radius) {
  const std::size_t bytes = 8 + 8 * static_cast<std::size_t>(select_capacity(width, rows, radius));
  if (!select_out_ || select_out_->size < bytes) {
    select_out_.reset();
    select_out_ = dev_.allocate(bytes);
  }
}

std::vector<detail::RawCandidate> VulkanBackend::select(const detail::Buffer& response, const detail::Buffer* mask,
                                                        const detail::SelectArgs& args) {
  const ImageBuffer& r = image(response);
  const std::uint32_t capacity = select_capacity(r.width, r.height, args.radius);
  reserve_select(r.width, r.height, args.radius);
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
