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
/// How K4's sweeps run: fused tiles (`fused` sweeps per call); full-image passes (on the host
/// CPU the colour orders kUntiledColour sweeps per call, elsewhere one); one full-image sweep
/// per call, the definition the tests compare against (`single`); or (the default) by frame
/// size on the host CPU, fused tiles on a GPU target.
enum class K4Path { automatic, fused, untiled, single };
void launch_horn_schunck(const Pipelines& pl, FaultHook* hook, detail::MemoryCounter& memory,
                         std::unique_ptr<FlowScratch>& scratch, const HlBuffer& i1, const HlBuffer& i2, HlBuffer& u,
                         HlBuffer& v, const detail::FlowArgs& args, K4Path path);

/// K5's steps (SPEC K5, kernels/pyramid_flow), on every target. The sweeps are K4's
/// hs_iterate on the warp's Ix, Iy, It; |w|^2 and the mask are computed on the host as K4's are.
/// What the steps keep between calls (a video reuses it every frame; a new frame size
/// replaces it), counted in `memory`: the sweeps' coefficient and ping-pong buffers per level
/// size, the per-row range of the frames, and the blur weights, all of them device buffers
/// of the backend's kind (on Vulkan padded to 64 bytes, halide_runtime.h).
class PyramidScratch {
 public:
  struct Level {
    Level(detail::MemoryCounter& m, int w, int h, const halide_device_interface_t* d, FaultHook* f)
        : rden(m, PixelType::f32, w, h, d, f), u2(m, PixelType::f32, w, h, d, f), v2(m, PixelType::f32, w, h, d, f) {}
    HlBuffer rden, u2, v2;
  };
  struct Rows {  ///< pf_range's per-row (min, max), 1 x height
    Rows(detail::MemoryCounter& m, int h, const halide_device_interface_t* d, FaultHook* f)
        : lo(m, PixelType::f32, 1, h, d, f), hi(m, PixelType::f32, 1, h, d, f) {}
    HlBuffer lo, hi;
  };
  explicit PyramidScratch(detail::MemoryCounter& memory) : memory_(memory) {}
  Level& level(int w, int h, const halide_device_interface_t* device, FaultHook* hook);
  Rows& rows(int h, const halide_device_interface_t* device, FaultHook* hook);
  /// The weights as a (2r + 1) x 1 f32 buffer, made once per set.
  HlBuffer& weights(std::span<const double> g, const halide_device_interface_t* device, FaultHook* hook);

 private:
  detail::MemoryCounter& memory_;
  std::vector<std::unique_ptr<Level>> levels_;
  std::unique_ptr<Rows> rows_;
  std::vector<std::pair<std::vector<float>, std::unique_ptr<HlBuffer>>> weights_;
};
std::pair<double, double> launch_pyramid_range(const Pipelines& pl, FaultHook* hook, PyramidScratch& scratch,
                                               const HlBuffer& a, const HlBuffer& b);
void launch_pyramid_normalise(const Pipelines& pl, FaultHook* hook, const HlBuffer& in, HlBuffer& out, double lo,
                              double hi);
void launch_pyramid_blur(const Pipelines& pl, FaultHook* hook, PyramidScratch& scratch, const HlBuffer& in,
                         HlBuffer& tmp, HlBuffer& out, std::span<const double> weights);
void launch_pyramid_reduce(const Pipelines& pl, FaultHook* hook, const HlBuffer& in, HlBuffer& out);
void launch_pyramid_prolong(const Pipelines& pl, FaultHook* hook, const HlBuffer& coarse, HlBuffer& fine);
void launch_pyramid_gradient(const Pipelines& pl, FaultHook* hook, const HlBuffer& b, HlBuffer& bx, HlBuffer& by);
void launch_pyramid_warp(const Pipelines& pl, FaultHook* hook, const HlBuffer& a, const HlBuffer& b, const HlBuffer& bx,
                         const HlBuffer& by, const HlBuffer& u, const HlBuffer& v, HlBuffer& ix, HlBuffer& iy,
                         HlBuffer& it);
void launch_pyramid_sweeps(const Pipelines& pl, FaultHook* hook, PyramidScratch& scratch, const HlBuffer& ix,
                           const HlBuffer& iy, const HlBuffer& it, HlBuffer& u, HlBuffer& v, const FlowParams& p,
                           K4Path path);
void launch_pyramid_magnitude(const HlBuffer& u, const HlBuffer& v, detail::Buffer* magnitude, detail::Buffer* mask,
                              double tau);

}  // namespace daa::halide
