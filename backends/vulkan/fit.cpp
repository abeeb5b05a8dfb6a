// backends/vulkan/fit.cpp - K3 launcher (kernels/fit/fit.comp): templates uploaded
// once per plan, one work group per candidate, float32 on the device.
#include <algorithm>
#include <cstring>

#include "vulkan_internal.h"

namespace daa::vulkan {

namespace {
constexpr int kFitFloats = detail::kFitRecordFloats;  // OUT in fit.comp
struct FitPush {
  std::int32_t width, height, stride, count, first;
};
static_assert(sizeof(FitPush) == 20);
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

std::vector<Fit> VulkanBackend::fit(const detail::Buffer& frameb, std::span<const Point> at,
                                    const detail::FitTemplates&, const void* plan_ptr) {
  const auto& plan = *static_cast<const FitPlanImpl*>(plan_ptr);
  const ImageBuffer& frame = image(frameb);
  if (at.empty()) return {};
  const std::size_t n = at.size();
  constexpr std::size_t kRecord = 4 * kFitFloats;
  auto points = dev_.allocate(sizeof(std::int32_t) * 2 * n), out = dev_.allocate(kRecord * n);
  std::vector<std::int32_t> xy(2 * n);
  for (std::size_t i = 0; i < n; ++i) {
    xy[2 * i] = at[i].x;
    xy[2 * i + 1] = at[i].y;
  }
  write(*points, xy.data(), xy.size() * sizeof(std::int32_t));
  const std::uint32_t max_x = dev_.properties().limits.maxComputeWorkGroupCount[0];
  // Group size: 64 on GPUs; on CPU devices the smallest power of two >= K (one thread per
  // σx index scans, the rest only load the window): lavapipe runs a group as 8-wide batches
  // switched at each barrier, so idle batches cost.
  std::int32_t wg = 64;
  if (dev_.properties().deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU)
    while (wg / 2 >= plan.sigma_count && wg > 8) wg /= 2;
  // The records are bound in groups within the descriptor range, each from a multiple of 32
  // entries (aligned for any minStorageBufferOffsetAlignment <= 256). The frame is bound
  // whole (the host bands larger ones).
  const std::size_t per_group = std::max<std::size_t>(32, dev_.max_range() / kRecord / 32 * 32);
  Batch batch(dev_);
  for (std::size_t first = 0; first < n; first += per_group) {
    const std::size_t end = std::min(n, first + per_group);
    const std::uint32_t count = static_cast<std::uint32_t>(end - first);
    const FitPush push{frame.width, frame.height, frame.stride, static_cast<std::int32_t>(end),
                       static_cast<std::int32_t>(first)};
    const std::uint32_t gx = std::min(count, max_x), gy = (count + gx - 1) / gx;
    batch.dispatch_groups(fit_k_, {wg, plan.r, plan.sigma_count, pixel_code(frame.type)},
                          {frame.mem.get(), Binding(points.get(), 8 * first, 8 * (end - first)), plan.templates.get(),
                           Binding(out.get(), kRecord * first, kRecord * (end - first))},
                          &push, gx, gy);
  }
  batch.submit();
  std::vector<float> rec(static_cast<std::size_t>(kFitFloats) * n);
  read(*out, rec.size() * sizeof(float), rec.data());
  std::vector<Fit> fits(n);
  for (std::size_t i = 0; i < n; ++i) fits[i] = detail::decode_fit_record(rec.data() + i * kFitFloats, at[i]);
  return fits;
}

}  // namespace daa::vulkan
