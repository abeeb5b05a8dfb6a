// backends/opencl/fit_launcher.cpp - K3 launcher: kernels/fit/fit.cl.
#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "backends/opencl/launchers.h"
#include "backends/reference/reference.h"

namespace daa::opencl {
namespace {
constexpr int kOutStride = 24;  // 19 descriptor values, sse, u0, v0, kx, ky (fit.cl)

std::string frame_options(PixelType t) {
  switch (t) {
    case PixelType::u8:
      return "-DPIXEL=uchar -DPIXEL_MAX=255.0f";
    case PixelType::u16:
      return "-DPIXEL=ushort -DPIXEL_MAX=65535.0f";
    case PixelType::f32:
      return "-DPIXEL=float -DPIXEL_IS_FLOAT=1";
  }
  return "";
}
}  // namespace

std::shared_ptr<const void> make_fit_plan(Runtime& rt, std::shared_ptr<const detail::FitTemplates> t,
                                          detail::MemoryCounter& memory) {
  auto plan = std::make_shared<ClFitPlan>();
  const std::vector<float> g(t->g.begin(), t->g.end()), sig(t->sigmas.begin(), t->sigmas.end());
  plan->g = DeviceMemory(rt.context(), g.size() * sizeof(float), memory);
  plan->sigmas = DeviceMemory(rt.context(), sig.size() * sizeof(float), memory);
  check(clEnqueueWriteBuffer(rt.queue(), plan->g.get(), CL_TRUE, 0, g.size() * sizeof(float), g.data(), 0, nullptr,
                             nullptr),
        "clEnqueueWriteBuffer(templates)");
  check(clEnqueueWriteBuffer(rt.queue(), plan->sigmas.get(), CL_TRUE, 0, sig.size() * sizeof(float), sig.data(), 0,
                             nullptr, nullptr),
        "clEnqueueWriteBuffer(sigmas)");
  plan->templates = std::move(t);
  return plan;
}

std::vector<Fit> launch_fit(Runtime& rt, const ClBuffer& frame, std::span<const Point> at, const ClFitPlan& plan,
                            detail::MemoryCounter& memory) {
  if (at.empty()) return {};
  const FitParams& p = plan.templates->params;
  const cl_int count = static_cast<cl_int>(at.size());
  std::vector<cl_int> pts(2 * at.size());
  for (std::size_t i = 0; i < at.size(); ++i) {
    pts[2 * i] = at[i].x;
    pts[2 * i + 1] = at[i].y;
  }
  DeviceMemory dpts(rt.context(), pts.size() * sizeof(cl_int), memory);
  DeviceMemory dout(rt.context(), at.size() * kOutStride * sizeof(float), memory);
  check(clEnqueueWriteBuffer(rt.queue(), dpts.get(), CL_FALSE, 0, pts.size() * sizeof(cl_int), pts.data(), 0, nullptr,
                             nullptr),
        "clEnqueueWriteBuffer(points)");
  const std::string options =
      frame_options(frame.type) + " -DR=" + std::to_string(p.r) + " -DK=" + std::to_string(p.sigma_count);
  cl_kernel k = rt.kernel(kFitSource, options, "fit");
  // Refinement (m > 0) runs on the host in float64 from the device's grid cell and window:
  // near the optimum the SSE differences LM must resolve (1e-4 relative of SSEs down to 1e-9)
  // are below float32's rounding of the residuals (exp() alone is off by ~1e-7 relative), so a
  // float32 LM stalls above the reference's SSE. refine = -1 asks the kernel for the windows.
  const bool host_refine = p.refine > 0;
  const std::size_t nn = static_cast<std::size_t>(2 * p.r + 1) * (2 * p.r + 1);
  DeviceMemory dwin;
  if (host_refine) dwin = DeviceMemory(rt.context(), at.size() * nn * sizeof(float), memory);
  const cl_int w = frame.width, h = frame.height, refine = host_refine ? -1 : 0;
  const cl_mem win = host_refine ? dwin.get() : nullptr;
  Runtime::set_args(k, frame.mem, w, h, dpts, count, plan.g, plan.sigmas, refine, dout, win);
  // Small groups: candidate lists are short and each work-item carries a whole window.
  const std::size_t lx = std::min<std::size_t>({rt.kernel_work_group(k), rt.device().max_item[0], 16});
  const std::size_t g1[1] = {at.size()}, l1[1] = {lx};
  rt.launch(k, 1, g1, l1, "fit");
  std::vector<float> res(at.size() * kOutStride);
  check(clEnqueueReadBuffer(rt.queue(), dout.get(), CL_TRUE, 0, res.size() * sizeof(float), res.data(), 0, nullptr,
                            nullptr),
        "clEnqueueReadBuffer(fits)");
  std::vector<Fit> out(at.size());
  for (std::size_t i = 0; i < at.size(); ++i) {
    const float* o = res.data() + i * kOutStride;
    Fit& f = out[i];
    f.x = at[i].x;
    f.y = at[i].y;
    for (int d = 0; d < kDescriptorSize; ++d) f.descriptor[d] = o[d];
    f.sse = o[19];
    f.u0 = static_cast<int>(o[20]);
    f.v0 = static_cast<int>(o[21]);
    f.sigma_x_index = static_cast<int>(o[22]);
    f.sigma_y_index = static_cast<int>(o[23]);
  }
  if (host_refine) {
    std::vector<float> raw(at.size() * nn);
    check(clEnqueueReadBuffer(rt.queue(), dwin.get(), CL_TRUE, 0, raw.size() * sizeof(float), raw.data(), 0, nullptr,
                              nullptr),
          "clEnqueueReadBuffer(windows)");
    const double scale = frame.type == PixelType::u8 ? 255.0 : frame.type == PixelType::u16 ? 65535.0 : 1.0;
    std::vector<double> V(nn);
    for (std::size_t i = 0; i < at.size(); ++i) {
      for (std::size_t k2 = 0; k2 < nn; ++k2) V[k2] = raw[i * nn + k2] / scale;
      reference::refine_fit(V, out[i], *plan.templates);
    }
  }
  return out;
}

}  // namespace daa::opencl
