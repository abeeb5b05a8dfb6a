// backends/opencl/launchers.h - the backend's device buffers and one launcher per kernel
// (internal to backends/opencl).
#pragma once

#include <memory>
#include <span>
#include <vector>

#include "backends/opencl/opencl_runtime.h"

namespace daa::opencl {

/// A device image: contiguous rows (stride == width) in one cl_mem.
struct ClBuffer final : detail::Buffer {
  DeviceMemory mem;
};

inline const ClBuffer& cl(const detail::Buffer& b) { return static_cast<const ClBuffer&>(b); }
inline ClBuffer& cl(detail::Buffer& b) { return static_cast<ClBuffer&>(b); }

/// "-DPIXEL=uchar" etc. for a pixel type.
std::string pixel_options(PixelType type);

/// K1 (morph_launcher.cpp).
void launch_morph(Runtime& rt, const ClBuffer& in, ClBuffer& bright, ClBuffer& dark, int w);

/// K2 device scratch: the candidate counter and list, grown as needed, kept between calls.
struct SelectScratch {
  DeviceMemory count, list;
};

/// K2 (select_launcher.cpp): SPEC order, at most args.max_count (allocations counted in `memory`).
std::vector<detail::RawCandidate> launch_select(Runtime& rt, const ClBuffer& response, const ClBuffer* mask,
                                                const detail::SelectArgs& args, SelectScratch& scratch,
                                                detail::MemoryCounter& memory);

/// K3 plan: the grid's 1-D templates and sigmas, uploaded once (float32).
struct ClFitPlan {
  std::shared_ptr<const detail::FitTemplates> templates;
  DeviceMemory g, sigmas;
};
std::shared_ptr<const void> make_fit_plan(Runtime& rt, std::shared_ptr<const detail::FitTemplates> t,
                                          detail::MemoryCounter& memory);

/// K3 (fit_launcher.cpp): one fit per point, in order.
std::vector<Fit> launch_fit(Runtime& rt, const ClBuffer& frame, std::span<const Point> at, const ClFitPlan& plan,
                            detail::MemoryCounter& memory);

/// K4 (horn_schunck_launcher.cpp): u, v hold the initial flow and receive the result.
/// fuse = iterations fused per launch (1 = the plain one-iteration-per-launch path).
void launch_horn_schunck(Runtime& rt, const ClBuffer& i1, const ClBuffer& i2, ClBuffer& u, ClBuffer& v,
                         const detail::FlowArgs& args, int fuse, detail::MemoryCounter& memory);

/// The device-resident K1 -> K2 -> K3 pipeline (frame_pipeline.cpp).
std::unique_ptr<detail::PipelineImpl> make_frame_pipeline(Runtime& rt, detail::MemoryCounter& memory,
                                                          const PipelineConfig& config);

/// Iterations fused per K4 launch: $DAA_OPENCL_K4_FUSE when set (test knob, 0 or 1 = plain
/// path), else the default for the variant and device type.
int k4_fuse(FlowVariant variant, bool cpu);

}  // namespace daa::opencl
