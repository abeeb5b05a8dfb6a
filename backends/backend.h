// backends/backend.h - the internal interface every backend implements.
//
// The host (host/src) validates every argument once; a backend receives only valid work on
// buffers it allocated itself. Nothing here is part of the public API.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "daa/context.h"
#include "daa/error.h"
#include "daa/image.h"
#include "daa/kernels.h"

namespace daa::detail {

/// A device-resident image. Backends derive from it to hold their handles.
struct Buffer {
  PixelType type = PixelType::u8;
  int width = 0;
  int height = 0;
  virtual ~Buffer() = default;
  std::size_t bytes() const {
    return pixel_size(type) * static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
};

/// K2 as a backend sees it: thresholds already converted to the map's own units so that
/// every backend compares exactly the same way. A pixel passes iff R > threshold_int
/// (u8/u16 maps) or R > threshold_f32 (f32 maps); both tests equal f(R) > T exactly.
struct SelectArgs {
  std::int64_t threshold_int = 0;
  float threshold_f32 = 0.0f;
  int radius = 1;
  int max_count = 1;
};

/// A K2 result before the host normalises the response: R in the map's units.
struct RawCandidate {
  int x = 0;
  int y = 0;
  double response = 0.0;
};

/// Host-side K3 templates: the 1-D Gaussians exp(-t^2 / (2 sigma_k^2)) for t in [-2r, 2r],
/// row k at offset k * (4r + 1). Backends upload them once per plan.
struct FitTemplates {
  FitParams params;
  std::vector<double> sigmas;  ///< the grid, sigma_count values
  std::vector<double> g;       ///< sigma_count x (4r + 1)
  int span() const { return 4 * params.r + 1; }
};

/// K4 as a backend sees it; u and v already hold the initial flow.
struct FlowArgs {
  FlowParams params;
  Buffer* magnitude = nullptr;  ///< f32, when asked for
  Buffer* mask = nullptr;       ///< u8, when asked for
};

/// Capability limits the host checks before it calls a backend.
struct Limits {
  /// The largest image the backend holds (a single buffer, or device memory where the
  /// backend splits images into bands itself).
  std::size_t max_buffer_bytes = SIZE_MAX;
};

/// A frame pipeline's backend state. The default one (make_default_pipeline) composes the
/// backend's kernels; device backends override it to keep everything on the device.
class PipelineImpl {
 public:
  virtual ~PipelineImpl() = default;
  virtual FrameResult run(ConstImageView frame, const Buffer* mask) = 0;
  /// Queues a frame for FrameStream. The default completes it at once; a backend that can
  /// overlap frame N+1's upload with frame N's compute overrides it (results in order).
  virtual std::future<FrameResult> submit(ConstImageView frame, const Buffer* mask) {
    std::promise<FrameResult> promise;
    try {
      promise.set_value(run(frame, mask));
    } catch (...) {
      promise.set_exception(std::current_exception());
    }
    return promise.get_future();
  }
  /// Blocks until every submitted frame has completed.
  virtual void finish() {}
  virtual std::size_t device_bytes_beyond_input() const = 0;
  PipelineConfig config;
};

/// Device memory the backend holds through its buffers and plans, for the memory budget
/// (DESIGN: nothing grows from frame to frame; the benchmark reports the peak per frame size).
struct MemoryCounter {
  std::size_t current = 0;
  std::size_t peak = 0;
  void add(std::size_t bytes) {
    current += bytes;
    if (current > peak) peak = current;
  }
  void remove(std::size_t bytes) { current -= bytes < current ? bytes : current; }
};

class Backend {
 public:
  virtual ~Backend() = default;

  /// Device bytes allocated now and at most since the last reset_peak. Backends call
  /// memory_.add / memory_.remove for every device allocation they make.
  MemoryStats memory() const { return {memory_.current, memory_.peak}; }
  void reset_peak_memory() { memory_.peak = memory_.current; }

  virtual std::string name() const = 0;
  virtual DeviceInfo device() const = 0;
  virtual Limits limits() const { return {}; }
  /// False once the device is lost.
  virtual bool usable() const { return true; }

  virtual std::unique_ptr<Buffer> allocate(PixelType type, int width, int height) = 0;
  virtual void upload(ConstImageView src, Buffer& dst) = 0;
  virtual void download(const Buffer& src, ImageView dst) = 0;

  /// K1: bright/dark have in's type and size.
  virtual void morph(const Buffer& in, Buffer& bright, Buffer& dark, const MorphParams& p) = 0;
  /// K2: SPEC order, at most max_count. mask is u8 of R's size or null.
  virtual std::vector<RawCandidate> select(const Buffer& response, const Buffer* mask, const SelectArgs& args) = 0;
  /// K3 plan: backends may upload the templates here; the default keeps them on the host.
  virtual std::shared_ptr<const void> make_fit_plan(std::shared_ptr<const FitTemplates> t) { return t; }
  /// K3: one fit per point, points inside the frame.
  virtual std::vector<Fit> fit(const Buffer& frame, std::span<const Point> at, const FitTemplates& templates,
                               const void* plan) = 0;
  /// K4: u, v (f32) hold the initial flow on entry and the result on return.
  virtual void horn_schunck(const Buffer& i1, const Buffer& i2, Buffer& u, Buffer& v, const FlowArgs& args) = 0;

  /// A pipeline for `config`; the default composes the kernels above.
  virtual std::unique_ptr<PipelineImpl> make_pipeline(const PipelineConfig& config);

  // ---- K5 primitives (SPEC K5). The host runs K5 once for every backend on these
  // (host/src/pyramid_flow.cpp); a backend implements only the device steps. All buffers are
  // f32 except the frames of pyramid_range / pyramid_normalise. A backend without them keeps
  // these defaults, which throw ErrorCategory::unsupported naming the primitive: K5 is never
  // run on the host behind a backend's back.

  /// min and max of f(I) over both frames (same type and size).
  virtual std::pair<double, double> pyramid_range(const Buffer& i1, const Buffer& i2);
  /// out = (f(in) - lo) / (hi - lo), hi > lo.
  virtual void pyramid_normalise(const Buffer& in, Buffer& out, double lo, double hi);
  /// Separable blur: rows of `in` into `tmp`, columns of `tmp` into `out` (out may be in),
  /// replicate border; `weights` has an odd count, its centre in the middle.
  virtual void pyramid_blur(const Buffer& in, Buffer& tmp, Buffer& out, std::span<const double> weights);
  /// out (ceil(W/2) x ceil(H/2)) = the 2x2 mean of in, replicate.
  virtual void pyramid_reduce(const Buffer& in, Buffer& out);
  /// fine = 2 * bilinear(coarse, (x - 1/2) / 2, (y - 1/2) / 2), replicate.
  virtual void pyramid_prolong(const Buffer& coarse, Buffer& fine);
  /// Central differences of b (replicate).
  virtual void pyramid_gradient(const Buffer& b, Buffer& bx, Buffer& by);
  /// One warp's linearisation at (u, v): bicubic B, Bx, By at (x + u, y + v) into Ix, Iy and
  /// It = B(x + u, y + v) - A - Ix u - Iy v.
  virtual void pyramid_warp(const Buffer& a, const Buffer& b, const Buffer& bx, const Buffer& by, const Buffer& u,
                            const Buffer& v, Buffer& ix, Buffer& iy, Buffer& it);
  /// params.iterations K4 sweeps (alpha, variant, omega) on the given Ix, Iy, It, u and v in
  /// place; next_u, next_v are scratch of the same size for jacobi (null for the others).
  virtual void pyramid_sweeps(const Buffer& ix, const Buffer& iy, const Buffer& it, Buffer& u, Buffer& v,
                              Buffer* next_u, Buffer* next_v, const FlowParams& params);
  /// |w|^2 = u^2 + v^2 into magnitude and (|w|^2 > tau) * 255 into the u8 mask, each if given.
  virtual void pyramid_magnitude(const Buffer& u, const Buffer& v, Buffer* magnitude, Buffer* mask, double tau);

 protected:
  MemoryCounter memory_;
};

/// The pipeline every backend gets unless it overrides make_pipeline: K1 into two maps,
/// K2 on each, K3 on the frame, all through the backend's own calls and buffers.
std::unique_ptr<PipelineImpl> make_default_pipeline(Backend& backend, const PipelineConfig& config);

/// Builds the templates of a (valid) parameter set.
std::shared_ptr<const FitTemplates> make_fit_templates(const FitParams& params);

/// Converts a K2 threshold in f(R) units to the map's own units (see SelectArgs).
SelectArgs make_select_args(PixelType type, const SelectParams& params);

/// One row of the backend registry (DESIGN.md): name, can it run here (and why not), open.
struct BackendEntry {
  std::string name;
  int priority = 0;  ///< "auto" picks the available backend with the highest priority
  /// Returns the devices; throws daa::Error(unsupported) with the reason when unavailable.
  std::function<std::vector<DeviceInfo>()> probe;
  /// Opens the backend on the device `selector` names ("" = default, "N" or a substring).
  std::function<std::unique_ptr<Backend>(const std::string& selector)> open;
};

/// The one table of backends built into this library.
const std::vector<BackendEntry>& registry();

}  // namespace daa::detail
