// backends/vulkan/launch_fit.cpp - K3 launcher (kernels/fit/fit.comp): templates uploaded
// once per plan, one work group per candidate, float32 on the device.
#include <cstring>

#include "../reference/reference.h"
#include "vulkan_internal.h"

namespace daa::vulkan {

namespace {
constexpr int kFitFloats = 24;  // OUT in fit.comp: 19 descriptor values, sse, u0, v0, kx, ky
struct FitPush {
  std::int32_t width, height, stride, count;
};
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

void VulkanBackend::record_fit(Batch& batch, const ImageBuffer& frame, const Allocation& points, std::uint32_t count,
                               const FitPlanImpl& plan, const Allocation& out) {
  const FitPush push{frame.width, frame.height, frame.stride, static_cast<std::int32_t>(count)};
  const std::uint32_t max_x = dev_.properties().limits.maxComputeWorkGroupCount[0];
  const std::uint32_t gx = std::min(count, max_x), gy = (count + gx - 1) / gx;
  batch.dispatch_groups(fit_k_, {64, plan.r, plan.sigma_count, pixel_code(frame.type)},
                        {frame.mem.get(), &points, plan.templates.get(), &out}, &push, gx, gy);
}

std::vector<Fit> VulkanBackend::decode_fits(const float* rec, std::span<const Point> at) {
  std::vector<Fit> fits(at.size());
  for (std::size_t i = 0; i < at.size(); ++i) {
    const float* r = rec + i * kFitFloats;
    Fit& f = fits[i];
    f.x = at[i].x;
    f.y = at[i].y;
    for (int k = 0; k < kDescriptorSize; ++k) f.descriptor[k] = r[k];
    f.sse = r[19];
    f.u0 = static_cast<int>(r[20]);
    f.v0 = static_cast<int>(r[21]);
    f.sigma_x_index = static_cast<int>(r[22]);
    f.sigma_y_index = static_cast<int>(r[23]);
  }
  return fits;
}

std::vector<Fit> VulkanBackend::fit(const detail::Buffer& frame, std::span<const Point> at,
                                    const detail::FitTemplates& t, const void* plan_ptr) {
  const auto* plan = static_cast<const FitPlanImpl*>(plan_ptr);
  if (at.empty()) return {};
  const std::uint32_t n = static_cast<std::uint32_t>(at.size());
  auto points = dev_.allocate(sizeof(std::int32_t) * 2 * n);
  std::vector<std::int32_t> xy(2 * n);
  for (std::uint32_t i = 0; i < n; ++i) {
    xy[2 * i] = at[i].x;
    xy[2 * i + 1] = at[i].y;
  }
  write(*points, xy.data(), xy.size() * sizeof(std::int32_t));
  auto out = dev_.allocate(sizeof(float) * kFitFloats * n);
  Batch batch(dev_);
  record_fit(batch, image(frame), *points, n, *plan, *out);
  batch.submit();
  std::vector<float> rec(static_cast<std::size_t>(kFitFloats) * n);
  read(*out, rec.size() * sizeof(float), rec.data());
  std::vector<Fit> fits = decode_fits(rec.data(), at);
  if (t.params.refine > 0) {
    // LM runs on the host in float64 from the device's grid cell (as on OpenCL): near the
    // optimum it resolves SSE differences below float32's rounding of the residuals.
    HostImage host(frame.type, frame.width, frame.height);
    download(frame, host.view());
    reference::refine_fits(host.view(), fits, t);
  }
  return fits;
}

}  // namespace daa::vulkan
