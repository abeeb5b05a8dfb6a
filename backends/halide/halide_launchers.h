// backends/halide/halide_launchers.h - one launcher per kernel for every Halide backend: each
// picks the generated library of the target and pixel type, wraps the buffers and checks the
// result. The target (host CPU, OpenCL, Vulkan, CUDA) is a table of generated functions;
// the launchers are the same code for all of them.
#pragma once

#include "halide_runtime.h"

namespace daa::halide {

/// The Halide targets libdaa may hold, one backend each.
enum class Api { cpu, opencl, vulkan, cuda };

/// The generated pipelines of one target (defined in halide_launchers.cpp).
struct Pipelines;
/// Null when this build has no libraries for `api` (DAA_HALIDE_GPU_APIS).
const Pipelines* pipelines(Api api);
/// The device interface of the target's runtime; null for the host CPU.
const halide_device_interface_t* device_interface(const Pipelines& pl);

// Every launcher's pipeline calls, and the device allocations and copies of its scratch
// buffers, go through `hook` (the backend's test-only fault hook; null: none).
void launch_morph(const Pipelines& pl, FaultHook* hook, const HlBuffer& in, HlBuffer& bright, HlBuffer& dark,
                  const MorphParams& p);
std::vector<detail::RawCandidate> launch_select(const Pipelines& pl, FaultHook* hook, detail::MemoryCounter& memory,
                                                const HlBuffer& response, const HlBuffer* mask,
                                                const detail::SelectArgs& args);
/// K3 grid search and descriptor (refine = 0); templates converted to float once per plan.
struct FitPlan {
  std::vector<float> templates;  ///< span x K, row k = exp(-t^2 / (2 sigma_k^2)), t in [-2r, 2r]
  std::vector<float> sigmas;
};
std::shared_ptr<const FitPlan> make_fit_plan(const detail::FitTemplates& t);
std::vector<Fit> launch_fit(const Pipelines& pl, FaultHook* hook, const HlBuffer& frame, std::span<const Point> at,
                            const detail::FitTemplates& t, const FitPlan& plan);
/// K4 scratch: the coefficients and the second u, v of the ping-pong. Kept by the backend
/// between calls of one frame size (a fresh 6 x 4 x W x H bytes per call cost more in page
/// faults than a few sweeps), counted in its memory.
struct FlowScratch {
  FlowScratch(detail::MemoryCounter& m, int w, int h, const halide_device_interface_t* d, FaultHook* f)
      : ix(m, PixelType::f32, w, h, d, f),
        iy(m, PixelType::f32, w, h, d, f),
        it(m, PixelType::f32, w, h, d, f),
        rden(m, PixelType::f32, w, h, d, f),
        u2(m, PixelType::f32, w, h, d, f),
        v2(m, PixelType::f32, w, h, d, f) {}
  HlBuffer ix, iy, it, rden, u2, v2;
};
void launch_horn_schunck(const Pipelines& pl, FaultHook* hook, detail::MemoryCounter& memory,
                         std::unique_ptr<FlowScratch>& scratch, const HlBuffer& i1, const HlBuffer& i2, HlBuffer& u,
                         HlBuffer& v, const detail::FlowArgs& args, bool untiled);

}  // namespace daa::halide
