// backends/opencl/fit.cpp - K3 launcher: kernels/fit/fit.cl.
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "backends/opencl/launchers.h"

namespace daa::opencl {

std::shared_ptr<const void> make_fit_plan(Runtime& rt, std::shared_ptr<const detail::FitTemplates> t,
                                          detail::MemoryCounter& memory) {
  auto plan = std::make_shared<ClFitPlan>();
  const std::vector<float> sig(t->sigmas.begin(), t->sigmas.end());
  // Tails below 1e-15 read as 0, as on halide (fit_generator.cpp): the narrow rows end in
  // float32 denormals, and a multiply that reads one can take a microcode assist.
  std::vector<float> g(t->g.size());
  std::transform(t->g.begin(), t->g.end(), g.begin(),
                 [](double v) { return v < 1e-15 ? 0.0f : static_cast<float>(v); });
  plan->g = DeviceMemory(rt.context(), g.size() * sizeof(float), memory, CL_MEM_READ_WRITE, &rt.faults());
  plan->sigmas = DeviceMemory(rt.context(), sig.size() * sizeof(float), memory, CL_MEM_READ_WRITE, &rt.faults());
  check(rt.transfer([&] {
    return clEnqueueWriteBuffer(rt.queue(), plan->g.get(), CL_TRUE, 0, g.size() * sizeof(float), g.data(), 0, nullptr,
                                nullptr);
  }),
        "clEnqueueWriteBuffer(templates)");
  check(rt.transfer([&] {
    return clEnqueueWriteBuffer(rt.queue(), plan->sigmas.get(), CL_TRUE, 0, sig.size() * sizeof(float), sig.data(), 0,
                                nullptr, nullptr);
  }),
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
  DeviceMemory dpts(rt.context(), pts.size() * sizeof(cl_int), memory, CL_MEM_READ_WRITE, &rt.faults());
  DeviceMemory dout(rt.context(), at.size() * detail::kFitRecordFloats * sizeof(float), memory, CL_MEM_READ_WRITE,
                    &rt.faults());
  // Blocking: after a later failure (a launch error) `pts` is gone before a queued write ran.
  check(rt.transfer([&] {
    return clEnqueueWriteBuffer(rt.queue(), dpts.get(), CL_TRUE, 0, pts.size() * sizeof(cl_int), pts.data(), 0, nullptr,
                                nullptr);
  }),
        "clEnqueueWriteBuffer(points)");
  const std::string options =
      frame_options(frame.type) + " -DR=" + std::to_string(p.r) + " -DK=" + std::to_string(p.sigma_count);
  cl_kernel k = rt.kernel(kFitSource, options, "fit");
  const cl_int w = frame.width, h = frame.height, refine = 0;  // refinement is the host's
  Runtime::set_args(k, frame.mem, w, h, dpts, count, plan.g, plan.sigmas, refine, dout, static_cast<cl_mem>(nullptr));
  // Small groups: candidate lists are short and each work-item carries a whole window.
  const std::size_t lx = std::min<std::size_t>({rt.kernel_work_group(k), rt.device().max_item[0], 16});
  const std::size_t g1[1] = {at.size()}, l1[1] = {lx};
  rt.launch(k, 1, g1, l1, "fit");
  std::vector<float> res(at.size() * detail::kFitRecordFloats);
  check(rt.transfer([&] {
    return clEnqueueReadBuffer(rt.queue(), dout.get(), CL_TRUE, 0, res.size() * sizeof(float), res.data(), 0, nullptr,
                               nullptr);
  }),
        "clEnqueueReadBuffer(fits)");
  std::vector<Fit> out(at.size());
  for (std::size_t i = 0; i < at.size(); ++i)
    out[i] = detail::decode_fit_record(res.data() + i * detail::kFitRecordFloats, at[i]);
  return out;
}

}  // namespace daa::opencl
