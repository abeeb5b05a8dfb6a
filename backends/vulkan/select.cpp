// backends/vulkan/select.cpp - K2 launcher (kernels/select/select.comp): the device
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

std::uint32_t select_capacity(int width, int height, int radius) {
  const std::uint64_t q1 = static_cast<std::uint64_t>(radius) + 1;
  return static_cast<std::uint32_t>(((width + q1 - 1) / q1) * ((height + q1 - 1) / q1));
}

std::vector<detail::RawCandidate> finish_select(const std::uint32_t* items, std::uint32_t count, int width,
                                                int max_count) {
  std::vector<detail::RawCandidate> out(count);
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::uint32_t id = items[2 * i];
    float r;
    std::memcpy(&r, &items[2 * i + 1], sizeof r);
    out[i] = {static_cast<int>(id % static_cast<std::uint32_t>(width)),
              static_cast<int>(id / static_cast<std::uint32_t>(width)), static_cast<double>(r)};
  }
  // u8/u16 responses arrive as exact float integers, f32 as themselves
  detail::spec_order(out, max_count);
  return out;
}

}  // namespace

long long VulkanBackend::select_max_rows(int width, int radius) const {
  // The list is bound whole: 8 + 8 ceil(W/(q+1)) ceil(rows/(q+1)) bytes within the range.
  const long long q1 = radius + 1LL, per_band = (width + q1 - 1) / q1;
  return static_cast<long long>((dev_.max_range() - 8) / 8) / per_band * q1;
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
  const int q = args.radius;
  const std::uint32_t capacity = select_capacity(r.width, r.height, q);
  reserve_select(r.width, r.height, q);
  // Integer maps compare R > k with R <= 65535: clamping k to [-1, 65536] keeps every
  // comparison's outcome and lets the shader compare in float exactly.
  const std::int64_t t = std::clamp<std::int64_t>(args.threshold_int, -1, 65536);
  const std::int32_t wg = static_cast<std::int32_t>(dev_.work_group_size());
  // Pixels per invocation (select.comp's RUN): 16 while a run's full window scans, at most
  // 8 (the 3x3 ring's survivors are never neighbours) of (2q+1) (ceil((2q+1)/P) + 2) loop
  // iterations each (rows of uvec4 of P = 16, 8, 4 pixels for u8, u16, f32), stay under
  // llvmpipe's 65535 per invocation (q <= 162, 116, 83); else 1, whose scan runs
  // (2q+1) (ceil((2q+1)/8) + 1) + 12 (q = 256: 34k).
  const long long side = 2LL * q + 1, per_vec = 16 / static_cast<long long>(pixel_size(r.type));
  const long long scan16 = side * ((side + per_vec - 1) / per_vec + 2);
  const int run = 8 * scan16 <= 60000 ? 16 : 1;
  const SelectPush push{r.width, r.height, r.stride, q, args.threshold_f32, static_cast<std::int32_t>(t), capacity};
  Batch batch(dev_);
  batch.fill(*select_out_, 8, 0);
  batch.barrier();
  // Without a mask the response stands in for binding 1, which the shader skips.
  batch.dispatch(select_k_, {wg, pixel_code(r.type), mask ? 1 : 0, run},
                 {r.mem.get(), mask ? image(*mask).mem.get() : r.mem.get(), select_out_.get()}, &push,
                 static_cast<std::uint32_t>(r.stride / run) * static_cast<std::uint32_t>(r.height));
  batch.submit();
  std::uint32_t head[2];
  read(*select_out_, sizeof head, head);
  if (head[0] > capacity)
    throw Error(ErrorCategory::device, "vulkan: K2 found " + std::to_string(head[0]) +
                                           " candidates, above the proven bound " + std::to_string(capacity));
  std::vector<std::uint32_t> all(2 + 2 * static_cast<std::size_t>(head[0]));
  read(*select_out_, all.size() * 4, all.data());
  return finish_select(all.data() + 2, head[0], r.width, args.max_count);
}

}  // namespace daa::vulkan
