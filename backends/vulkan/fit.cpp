// backends/vulkan/fit.cpp - K3 launcher (kernels/fit/fit.comp): templates uploaded
// once per plan, one work group per candidate, float32 on the device.
#include <algorithm>
#include <cstring>

#include "bands.h"

namespace daa::vulkan {

namespace {
constexpr int kFitFloats = detail::kFitRecordFloats;  // OUT in fit.comp
struct FitPush {
  std::int32_t width, height, stride, count, first, origin, item_origin;
};
static_assert(sizeof(FitPush) == 28);
}  // namespace

std::shared_ptr<const void> VulkanBackend::make_fit_plan(std::shared_ptr<const detail::FitTemplates> t) {
  auto plan = std::make_shared<FitPlanImpl>();
  plan->r = t->params.r;
  plan->sigma_count = t->params.sigma_count;
  // Layout of fit.comp's Templates block: sigmas[K], then g[K * (4r + 1)], as float.
  std::vector<float> host(t->sigmas.begin(), t->sigmas.end());
  host.insert(host.end(), t->g.begin(), t->g.end());
  plan->templates = dev_.allocate(host.size() * sizeof(float));
  write(*plan->templates, host.data(), host.size() * sizeof(float));
  return plan;
}

std::vector<std::uint32_t> VulkanBackend::record_fit(Batch& batch, const ImageBuffer& frame, std::span<const Point> at,
                                                     const Allocation& points, const FitPlanImpl& plan,
                                                     const Allocation& out) {
  const int r = plan.r;
  const std::size_t row = row_bytes(frame);
  // Points in the order the device holds them: as given where the frame fits one
  // descriptor; else by row, so that consecutive groups read bands of rows (bands.h).
  std::vector<std::uint32_t> order(at.size());
  for (std::uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  const bool banded = plan_bands(dev_, frame.height, row, 0, 0, 1, "fit").size() > 1;
  if (banded) std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return at[a].y < at[b].y; });
  std::vector<std::int32_t> xy(2 * at.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    xy[2 * i] = at[order[i]].x;
    xy[2 * i + 1] = at[order[i]].y;
  }
  write(points, xy.data(), xy.size() * sizeof(std::int32_t));
  const std::uint32_t max_x = dev_.properties().limits.maxComputeWorkGroupCount[0];
  // Group size: 64 on GPUs; on CPU devices the smallest power of two >= K (one thread per
  // σx index scans, the rest only load the window): lavapipe runs a group as 8-wide batches
  // switched at each barrier, so idle batches cost.
  std::int32_t wg = 64;
  if (dev_.properties().deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU)
    while (wg / 2 >= plan.sigma_count && wg > 8) wg /= 2;
  const VkDeviceSize range = dev_.max_range(), slack = dev_.offset_alignment() - 1;
  constexpr std::size_t kRecord = 4 * kFitFloats;
  for (std::size_t first = 0; first < order.size();) {
    // A group: the points and records bound from a multiple of 32 entries (aligned for any
    // minStorageBufferOffsetAlignment <= 256), within the range, and where the frame is
    // banded the rows of all its windows within the range too.
    const std::size_t base = first / 32 * 32;
    const int y0 = at[order[first]].y;
    auto room_for = [&](std::size_t e) {
      if ((e + 1 - base) * kRecord > range) return false;
      return !banded || static_cast<VkDeviceSize>(at[order[e]].y - y0 + 2 * r + 1) * row + slack <= range;
    };
    std::size_t end = first + 1;
    while (end < order.size() && room_for(end)) ++end;
    const RowsBinding f = banded ? bind_rows(dev_, frame, y0 - r, at[order[end - 1]].y + r + 1)
                                 : RowsBinding{Binding(frame.mem.get()), 0};
    if (banded && f.binding.size > range)
      throw Error(ErrorCategory::unsupported, "vulkan: fit windows of " + std::to_string(2 * r + 1) + " rows of " +
                                                  std::to_string(row) + " bytes exceed the descriptor range " +
                                                  std::to_string(range));
    const std::uint32_t n = static_cast<std::uint32_t>(end - first);
    const FitPush push{frame.width,
                       frame.height,
                       frame.stride,
                       static_cast<std::int32_t>(end),
                       static_cast<std::int32_t>(first),
                       f.origin,
                       static_cast<std::int32_t>(base)};
    const std::uint32_t gx = std::min(n, max_x), gy = (n + gx - 1) / gx;
    batch.dispatch_groups(fit_k_, {wg, plan.r, plan.sigma_count, pixel_code(frame.type)},
                          {f.binding, Binding(&points, 8 * base, 8 * (end - base)), plan.templates.get(),
                           Binding(&out, kRecord * base, kRecord * (end - base))},
                          &push, gx, gy);
    first = end;
  }
  return order;
}

std::vector<Fit> VulkanBackend::decode_fits(const float* rec, std::span<const Point> at,
                                            const std::vector<std::uint32_t>& order) {
  std::vector<Fit> fits(at.size());
  for (std::size_t i = 0; i < at.size(); ++i) {
    const float* r = rec + i * kFitFloats;
    fits[order[i]] = detail::decode_fit_record(r, at[order[i]]);
  }
  return fits;
}

std::vector<Fit> VulkanBackend::fit(const detail::Buffer& frame, std::span<const Point> at, const detail::FitTemplates&,
                                    const void* plan_ptr) {
  const auto* plan = static_cast<const FitPlanImpl*>(plan_ptr);
  if (at.empty()) return {};
  const std::uint32_t n = static_cast<std::uint32_t>(at.size());
  auto points = dev_.allocate(sizeof(std::int32_t) * 2 * n);
  auto out = dev_.allocate(sizeof(float) * kFitFloats * n);
  Batch batch(dev_);
  const auto order = record_fit(batch, image(frame), at, *points, *plan, *out);
  batch.submit();
  std::vector<float> rec(static_cast<std::size_t>(kFitFloats) * n);
  read(*out, rec.size() * sizeof(float), rec.data());
  return decode_fits(rec.data(), at, order);
}

}  // namespace daa::vulkan
