// backends/halide/halide_launchers.h - one launcher per kernel for the host-CPU Halide
// backend: each picks the generated library of the pixel type, wraps the buffers and checks
// the result.
#pragma once

#include "halide_runtime.h"

namespace daa::halide {

void launch_morph(const HostBuffer& in, HostBuffer& bright, HostBuffer& dark, const MorphParams& p);
std::vector<detail::RawCandidate> launch_select(detail::MemoryCounter& memory, const HostBuffer& response,
                                                const HostBuffer* mask, const detail::SelectArgs& args);
/// K3 grid search and descriptor (refine = 0); templates converted to float once per plan.
struct FitPlan {
  std::vector<float> templates;  ///< span x K, row k = exp(-t^2 / (2 sigma_k^2)), t in [-2r, 2r]
  std::vector<float> sigmas;
};
std::shared_ptr<const FitPlan> make_fit_plan(const detail::FitTemplates& t);
std::vector<Fit> launch_fit(const HostBuffer& frame, std::span<const Point> at, const detail::FitTemplates& t,
                            const FitPlan& plan);
/// K4 scratch: the coefficients and the second u, v of the ping-pong. Kept by the backend
/// between calls of one frame size (a fresh 6 x 4 x W x H bytes per call cost more in page
/// faults than a few sweeps), counted in its memory.
struct FlowScratch {
  FlowScratch(detail::MemoryCounter& m, int w, int h)
      : ix(m, PixelType::f32, w, h), iy(m, PixelType::f32, w, h), it(m, PixelType::f32, w, h),
        rden(m, PixelType::f32, w, h), u2(m, PixelType::f32, w, h), v2(m, PixelType::f32, w, h) {}
  HostBuffer ix, iy, it, rden, u2, v2;
};
void launch_horn_schunck(detail::MemoryCounter& memory, std::unique_ptr<FlowScratch>& scratch, const HostBuffer& i1,
                         const HostBuffer& i2, HostBuffer& u, HostBuffer& v, const detail::FlowArgs& args,
                         bool untiled);

}  // namespace daa::halide
