// backends/opencl/launchers.h - the backend's device buffers and one launcher per kernel
// (internal to backends/opencl).
#pragma once

#include <memory>
#include <span>
#include <vector>

#include "backends/opencl/opencl_runtime.h"

namespace daa::opencl {

/// A device image: contiguous rows (stride == width) in one cl_mem, or, when the image is
/// larger than the device's largest allocation, in row bands (buffers.cpp): rows
/// [k * band_rows, (k + 1) * band_rows) in bands[k]. Kernels only ever see single-buffer
/// images; the host runs them on windows gathered from the bands (host/src/bands.cpp).
struct ClBuffer final : detail::Buffer {
  DeviceMemory mem;
  std::vector<DeviceMemory> bands;
  int band_rows = 0;
  bool banded() const override { return !bands.empty(); }
};

inline const ClBuffer& cl(const detail::Buffer& b) { return static_cast<const ClBuffer&>(b); }
inline ClBuffer& cl(detail::Buffer& b) { return static_cast<ClBuffer&>(b); }

/// "-DPIXEL=uchar" etc. for a pixel type.
std::string pixel_options(PixelType type);
/// The frame options of the kernels that read f(I) (fit.cl, horn_schunck.cl, pyramid_flow.cl):
/// the pixel type and its maximum, or PIXEL_IS_FLOAT (buffers.cpp).
std::string frame_options(PixelType type);

/// K1 (morph.cpp).
void launch_morph(Runtime& rt, const ClBuffer& in, ClBuffer& bright, ClBuffer& dark, int w);

/// K2 device scratch: the candidate counter and list, grown as needed, kept between calls.
struct SelectScratch {
  DeviceMemory count, list;
};

/// K2's scratch at its bound for width x rows maps with radius q (select.cpp).
void reserve_select_scratch(Runtime& rt, int width, int rows, int radius, SelectScratch& scratch,
                            detail::MemoryCounter& memory);
/// K2 (select.cpp): SPEC order, at most args.max_count (allocations counted in `memory`).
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

/// K3 (fit.cpp): one fit per point, in order.
std::vector<Fit> launch_fit(Runtime& rt, const ClBuffer& frame, std::span<const Point> at, const ClFitPlan& plan,
                            detail::MemoryCounter& memory);

/// K4 (horn_schunck.cpp): u, v hold the initial flow and receive the result.
/// fuse = iterations fused per launch (1 = the plain one-iteration-per-launch path).
void launch_horn_schunck(Runtime& rt, const ClBuffer& i1, const ClBuffer& i2, ClBuffer& u, ClBuffer& v,
                         const detail::FlowArgs& args, int fuse, detail::MemoryCounter& memory);

// ---- device images (buffers.cpp): single buffers, or row bands above max_alloc().

/// A device image of the given size: one buffer when it fits Runtime::max_alloc(), else
/// row bands. Throws out_of_memory naming the sizes when even one row does not fit.
std::unique_ptr<ClBuffer> allocate_image(Runtime& rt, PixelType type, int width, int height,
                                         detail::MemoryCounter& memory);
/// Blocking upload on `queue` (default: the compute queue).
void upload_image(Runtime& rt, ConstImageView src, ClBuffer& dst, cl_command_queue queue = nullptr);
void download_image(Runtime& rt, const ClBuffer& src, ImageView dst);
/// Enqueues copies of rows [y0, y1) of src to rows [dst_y, dst_y + y1 - y0) of dst (same
/// type and width; either may be banded).
void copy_rows(Runtime& rt, const ClBuffer& src, int y0, int y1, ClBuffer& dst, int dst_y);

/// Iterations fused per K4 launch: the k4_fuse option when given (1 = plain path), else the
/// default for the variant and device type.
int k4_fuse(const Runtime& rt, FlowVariant variant);

}  // namespace daa::opencl
