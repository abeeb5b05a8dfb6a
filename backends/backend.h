// backends/backend.h - the internal interface every backend implements.
//
// The host (host/src) validates every argument once; a backend receives only valid work on
// buffers it allocated itself. Nothing here is part of the public API.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <future>
#include <initializer_list>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "daa/context.h"
#include "daa/error.h"
#include "daa/image.h"
#include "daa/kernels.h"
#include "faults.h"

namespace daa::detail {

/// A device-resident image. Backends derive from it to hold their handles.
struct Buffer {
  PixelType type = PixelType::u8;
  int width = 0;
  int height = 0;
  virtual ~Buffer() = default;
  /// True when the backend holds the image as row bands (above Limits::max_window_bytes):
  /// kernels then run on windows the host gathers (host/src/bands.cpp).
  virtual bool banded() const { return false; }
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
  /// The largest buffer a kernel takes whole; larger images are banded (Buffer::banded()).
  std::size_t max_window_bytes = SIZE_MAX;
  /// What bounds a window, for the error when no window fits: an allocation (out_of_memory)
  /// or, on Vulkan, the range one descriptor binds (unsupported).
  ErrorCategory window_error = ErrorCategory::out_of_memory;
  const char* window_limit = "largest buffer";
};

/// A frame pipeline (host/src/pipeline.cpp: one for every backend, on the calls below).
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
  /// Set by the host where it finishes the fits (refine > 0 on a backend that does not).
  std::shared_ptr<const FitTemplates> refine_templates;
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
  /// The test-only fault hook (faults.h) its device calls consult; null where it has none.
  virtual FaultPlan* faults() { return nullptr; }

  virtual std::unique_ptr<Buffer> allocate(PixelType type, int width, int height) = 0;
  /// Device bytes of one row of such an image (rows may be padded), which the host's window
  /// plans divide Limits::max_window_bytes by.
  virtual std::size_t row_pitch(PixelType type, int width) const {
    return pixel_size(type) * static_cast<std::size_t>(width);
  }
  virtual void upload(ConstImageView src, Buffer& dst) = 0;
  virtual void download(const Buffer& src, ImageView dst) = 0;
  /// Queues a copy of rows [y0, y1) of src to rows [dst_y, ...) of dst (same type and width;
  /// either may be banded). Only backends that band images (max_window_bytes) are asked.
  virtual void copy_rows(const Buffer& src, int y0, int y1, Buffer& dst, int dst_y);
  /// Waits for queued work (before the host releases the windows it used).
  virtual void finish() {}
  /// True where upload_concurrently may run on another thread while kernels run on other
  /// buffers (a second queue): a FrameStream then overlaps frame N+1's upload with frame N.
  virtual bool uploads_concurrently() const { return false; }
  virtual void upload_concurrently(ConstImageView src, Buffer& dst) { upload(src, dst); }

  // Kernel calls. Every image they get is a single buffer (never banded: the host gathers
  // windows, host/src/bands.cpp, from the halos each kernel declares in docs/SPEC.md).

  /// K1: bright/dark have in's type and size.
  virtual void morph(const Buffer& in, Buffer& bright, Buffer& dark, const MorphParams& p) = 0;
  /// K2: SPEC order, at most max_count. mask is u8 of R's size or null.
  virtual std::vector<RawCandidate> select(const Buffer& response, const Buffer* mask, const SelectArgs& args) = 0;
  /// The most map rows one K2 call takes at this width and radius (its candidate list must
  /// fit a buffer too); the host bands taller maps.
  virtual long long select_max_rows(int /*width*/, int /*radius*/) const { return INT64_MAX; }
  /// Gives back K2 scratch sized for the last call (after banded calls on small windows).
  virtual void release_scratch() {}
  /// Makes K2's scratch for width x rows maps at its bound now (a pipeline's budget is known
  /// before its first frame, and nothing is allocated per frame).
  virtual void reserve_select(int /*width*/, int /*rows*/, int /*radius*/) {}
  /// K3 plan: backends may upload the templates here; the default keeps them on the host.
  virtual std::shared_ptr<const void> make_fit_plan(std::shared_ptr<const FitTemplates> t) { return t; }
  /// K3: one fit per point, points inside the frame: the grid search and its descriptor.
  /// With refine > 0 the host finishes every fit in float64 (reference::refine_fits) from
  /// the grid cell, u0, v0 and the sigma indices returned here, unless refines_fits().
  virtual std::vector<Fit> fit(const Buffer& frame, std::span<const Point> at, const FitTemplates& templates,
                               const void* plan) = 0;
  /// True where fit() already refines in float64 (the reference).
  virtual bool refines_fits() const { return false; }
  /// K4 variants this backend runs; the host refuses the others naming the ones it has.
  /// gauss_seidel_lex (raster order) is sequential: the reference alone runs it.
  virtual bool runs(FlowVariant variant) const { return variant != FlowVariant::gauss_seidel_lex; }
  /// K4: u, v (f32) hold the initial flow on entry and the result on return.
  virtual void horn_schunck(const Buffer& i1, const Buffer& i2, Buffer& u, Buffer& v, const FlowArgs& args) = 0;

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

/// The K1 -> K2 -> K3 pipeline for `config` on `backend` (host/src/pipeline.cpp).
std::unique_ptr<PipelineImpl> make_pipeline(Backend& backend, const PipelineConfig& config);

/// Builds the templates of a (valid) parameter set.
std::shared_ptr<const FitTemplates> make_fit_templates(const FitParams& params);

/// Converts a K2 threshold in f(R) units to the map's own units (see SelectArgs).
SelectArgs make_select_args(PixelType type, const SelectParams& params);

/// Options after the device in an open spec, "name[:device][,key=value]...": limits a test
/// shrinks and the internal variants a test forces (DESIGN: variants as data, never getenv).
/// The host splits the spec and rejects keys the backend does not declare; the backend reads
/// values with the getters, which name the option, its value and the allowed range.
class OpenOptions {
 public:
  OpenOptions() = default;
  explicit OpenOptions(std::string backend) : backend_(std::move(backend)) {}
  void set(const std::string& key, const std::string& value) { values_[key] = value; }
  bool has(const std::string& key) const { return values_.count(key) != 0; }
  const std::map<std::string, std::string>& values() const { return values_; }
  /// The value of `key`, one of `allowed`; `fallback` when absent.
  std::string choice(const std::string& key, std::initializer_list<const char*> allowed,
                     const std::string& fallback) const;
  /// The value of `key` as an integer in [lo, hi]; `fallback` when absent.
  long long integer(const std::string& key, long long lo, long long hi, long long fallback) const;
  /// "1"/"on"/"true" or "0"/"off"/"false"; `fallback` when absent.
  bool flag(const std::string& key, bool fallback = false) const;
  /// The value as given (for paths); `fallback` when absent.
  std::string text(const std::string& key, const std::string& fallback = "") const;

 private:
  std::string backend_;
  std::map<std::string, std::string> values_;
};

/// One option a backend declares. `variants` lists the values that select internal code
/// paths: the shared test harness runs the kernel suites of `kernel` once per value against
/// the reference. An option with no variants is a limit or a switch (tests set it by hand).
struct OptionSpec {
  std::string key;
  std::string kernel;                 ///< "K1".."K4", or "" when it is not a kernel variant
  std::vector<std::string> variants;  ///< values the kernel suites also run (tests/harness.h)
  std::string help;                   ///< values, and what picks the default
};

/// One row of the backend registry (DESIGN.md): name, can it run here (and why not), open.
struct BackendEntry {
  std::string name;
  int priority = 0;  ///< "auto" picks the available backend with the highest priority
  /// Returns the devices; throws daa::Error(unsupported) with the reason when unavailable.
  std::function<std::vector<DeviceInfo>()> probe;
  /// Opens the backend on the device `selector` names ("" = default, "N" or a substring),
  /// with the options of the spec (only keys declared in `options`).
  std::function<std::unique_ptr<Backend>(const std::string& selector, const OpenOptions& options)> open;
  std::vector<OptionSpec> options;
};

/// The device a selector names among `names` (DESIGN: one parser for every backend): ""
/// gives `preferred` (e.g. the first GPU), "N" the N-th, anything else the first name that
/// contains it, case-insensitively. Throws invalid_argument listing the devices.
std::size_t pick_device(const std::string& backend, const std::vector<std::string>& names, std::size_t preferred,
                        const std::string& selector);

/// SPEC K2 order (R descending, then y, then x: a total order) and the first max_count.
void spec_order(std::vector<RawCandidate>& candidates, int max_count);

/// K2 where few pixels pass the threshold: every pixel of the marked runs (`runs` is
/// ceil(W / run_width) x H, row-major, nonzero = some pixel of the run may pass) with
/// mask != 0 (a null mask: every pixel), R > T and the SPEC window test, read from host
/// memory; not yet in SPEC order (spec_order). Backends whose maps live in host memory use it
/// after a device pass that marked the runs.
std::vector<RawCandidate> select_in_runs(ConstImageView map, const std::uint8_t* mask, const SelectArgs& args,
                                         const std::uint8_t* runs, int run_width);

/// Runs job(0) .. job(count - 1), on a backend's thread pool or (empty) one after another.
using ParallelFor = std::function<void(int count, const std::function<void(int)>& job)>;
/// K2's collection from a per-pixel test: the pixels whose byte in `marks` (W x H, row-major,
/// 0 or 1) is 1, with R read from `map`, in raster order (not yet in SPEC order), row stripes
/// run through `parallel`.
std::vector<RawCandidate> collect_marked(const std::uint8_t* marks, ConstImageView map, const ParallelFor& parallel);

/// Floats per K3 device record: 19 descriptor values, SSE, u0, v0, sigma_x index, sigma_y
/// index (fit.cl, fit.comp and the Halide generator write this layout).
inline constexpr int kFitRecordFloats = 24;
/// A fit from its device record, at the window centre `at`.
Fit decode_fit_record(const float* record, Point at);

/// The one table of backends built into this library.
const std::vector<BackendEntry>& registry();

}  // namespace daa::detail
