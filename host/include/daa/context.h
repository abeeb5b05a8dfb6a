// daa/context.h - contexts, device-resident images, kernel calls, plans and streams.
#pragma once

#include "daa/export.h"

#include <future>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "daa/image.h"
#include "daa/kernels.h"

namespace daa {

class Image;

namespace detail {
class Backend;
struct Buffer;
struct ContextState;
class PipelineImpl;
struct PyramidFlowState;
struct Access;  // host/src/access.h: the library's own way to a context's backend and an image's buffer
}  // namespace detail

/// One device a backend can run on.
struct DeviceInfo {
  std::string name;  ///< e.g. "cpu (scalar reference)", "pthread-AMD EPYC ..."
  std::string vendor;
  std::string driver;  ///< driver or runtime version
  std::string type;    ///< "cpu", "gpu", "dsp", ...
};

/// One entry of the backend registry, as seen on this machine.
struct BackendInfo {
  std::string name;  ///< "reference", "opencl", "vulkan", "halide", ...
  bool available = false;
  std::string reason;  ///< why it cannot run here (empty when available)
  std::vector<DeviceInfo> devices;
  /// Options its open spec takes ("opencl,k1=vector"): "key: values and default", one each.
  std::vector<std::string> options;
};

/// Device memory held by a context's images and plans, in bytes.
struct MemoryStats {
  std::size_t current = 0;  ///< held now
  std::size_t peak = 0;     ///< most held at once since the context opened (or the last reset)
};

/// Every backend this build knows, with whether it can run here and why not.
DAA_API std::vector<BackendInfo> list_backends();

/// The library version, "MAJOR.MINOR.PATCH".
DAA_API const char* version();

/// A device-resident image owned by one Context. Cheap to copy (shared handle). Passing it
/// to another context is an error.
class DAA_API Image {
 public:
  Image() = default;
  Image(const Image&) = default;
  Image(Image&&) noexcept = default;
  // By value and swap: the old buffer is released before its owner (a defaulted assignment
  // replaces owner_ first, and the backend could be destroyed under the buffer).
  Image& operator=(Image other) noexcept {
    buffer_.swap(other.buffer_);
    owner_.swap(other.owner_);
    return *this;
  }
  ~Image() = default;
  PixelType type() const;
  int width() const;
  int height() const;
  bool valid() const { return buffer_ != nullptr; }

 private:
  friend class Context;
  friend class FramePipeline;
  friend struct detail::Access;
  // owner_ first: members are destroyed in reverse order, so the buffer is released while
  // its backend still exists, even when the image outlives its Context (assignment keeps
  // that order too, see operator=).
  std::shared_ptr<detail::ContextState> owner_;
  std::shared_ptr<detail::Buffer> buffer_;
};

/// K1 outputs: the bright-on-dark map M+ and the dark-on-bright map M-.
struct MorphMaps {
  Image bright;
  Image dark;
};

/// K4 outputs (magnitude and mask only when asked for).
struct FlowResult {
  Image u;
  Image v;
  Image magnitude;  ///< f32 |w|^2, when FlowParams::want_magnitude
  Image mask;       ///< u8 0/255, when FlowParams::want_mask
};

/// Configuration of a K1 -> K2 -> K3 frame pipeline, fixed when the plan is made.
struct PipelineConfig {
  int width = 0;
  int height = 0;
  PixelType type = PixelType::u8;
  MorphParams morph;
  bool bright = true;  ///< select on M+
  bool dark = true;    ///< select on M-
  SelectParams select;
  FitParams fit;
};

/// Per-stage wall-clock times of one frame, in milliseconds.
/// Wall time of each stage of one frame, on the host's clock. The stages are consecutive
/// laps of one clock, so upload + morph + select + fit + merge == total (nothing between two
/// stages goes unmeasured). A FrameStream's upload overlaps the previous frame's compute.
struct StageTimes {
  double upload_ms = 0;  ///< frame to the device
  double morph_ms = 0;   ///< K1, both maps
  double select_ms = 0;  ///< K2, both polarities (and the mask's band rows when banded)
  double fit_ms = 0;     ///< K3 on every candidate, the host's float64 refinement included
  double merge_ms = 0;   ///< the bands' candidates merged in SPEC order, the result built
  double total_ms = 0;
};

/// What a frame pipeline returns: only candidates and their fits, never full maps.
struct FrameResult {
  std::vector<Candidate> candidates;  ///< bright ones first, then dark, each in K2 order
  std::vector<Fit> fits;              ///< fits[i] belongs to candidates[i]
  StageTimes times;
};

class FrameStream;

/// A K1 -> K2 -> K3 plan for one frame size: buffers and templates are made once; run()
/// only submits work. Move-only; belongs to the context that made it.
class DAA_API FramePipeline {
 public:
  FramePipeline();
  FramePipeline(FramePipeline&&) noexcept;
  FramePipeline& operator=(FramePipeline&&) noexcept;
  ~FramePipeline();

  const PipelineConfig& config() const;
  /// Runs one frame (size and type as configured). `mask`, if given, is a u8 image of the
  /// frame's size on the same context; pixels where it is 0 are never candidates.
  FrameResult run(ConstImageView frame, const Image* mask = nullptr);
  /// Device bytes the pipeline holds beyond its input frame (for the memory budget).
  std::size_t device_bytes_beyond_input() const;

 private:
  friend class Context;
  friend class FrameStream;
  const detail::Buffer* check_frame(ConstImageView frame, const Image* mask) const;
  std::shared_ptr<detail::ContextState> owner_;  // first: outlives impl_ (see Image)
  std::unique_ptr<detail::PipelineImpl> impl_;
};

/// An in-order stream of frames through one pipeline. submit() takes a copy of nothing: the
/// caller keeps `frame` alive and unchanged until its future is ready. Backends that can
/// overlap upload and compute do so; others complete each frame inside submit().
class DAA_API FrameStream {
 public:
  explicit FrameStream(FramePipeline& pipeline, const Image* mask = nullptr);
  ~FrameStream();
  FrameStream(const FrameStream&) = delete;
  FrameStream& operator=(const FrameStream&) = delete;

  /// Queues one frame; the future delivers its result (or its daa::Error).
  std::future<FrameResult> submit(ConstImageView frame);
  /// Waits until every submitted frame has completed.
  void finish();

 private:
  FramePipeline& pipeline_;
  const Image* mask_;
};

/// Precomputed K3 templates for one parameter set (SPEC: once per grid, never per candidate).
class DAA_API FitPlan {
 public:
  FitPlan() = default;
  FitPlan(const FitPlan&) = default;
  FitPlan(FitPlan&&) noexcept = default;
  FitPlan& operator=(FitPlan other) noexcept {  // impl_ released before owner_ (see Image)
    std::swap(params_, other.params_);
    impl_.swap(other.impl_);
    owner_.swap(other.owner_);
    return *this;
  }
  ~FitPlan() = default;
  const FitParams& params() const { return params_; }

 private:
  friend class Context;
  FitParams params_;
  std::shared_ptr<detail::ContextState> owner_;  // first: outlives impl_ (see Image)
  std::shared_ptr<const void> impl_;
};

/// A K5 plan for one frame size and type: the pyramid's buffers (every level's A, B, Bx,
/// By, Ix, Iy, It and coarse flow) are made once and reused by every call, so a video
/// holds the same device memory from frame to frame. Move-only; belongs to the context that
/// made it. Run it with Context::horn_schunck_pyramid(i1, i2, plan).
class DAA_API PyramidFlowPlan {
 public:
  PyramidFlowPlan();
  PyramidFlowPlan(PyramidFlowPlan&&) noexcept;
  PyramidFlowPlan& operator=(PyramidFlowPlan&&) noexcept;
  ~PyramidFlowPlan();

  const PyramidFlowParams& params() const;
  PixelType type() const;
  int width() const;
  int height() const;
  /// Pyramid levels used (SPEC K5 step 3), 1 = K4's single scale with warps.
  int levels() const;
  /// Device bytes the plan holds (the result images not included).
  std::size_t device_bytes() const;

 private:
  friend class Context;
  std::shared_ptr<detail::ContextState> owner_;  // first: outlives impl_ (see Image)
  std::unique_ptr<detail::PyramidFlowState> impl_;
};

/// A context: one backend on one device. Use from one thread at a time; open one context
/// per camera or device to run in parallel.
class DAA_API Context {
 public:
  /// Opens a backend by name: "reference", "opencl", "opencl:1", "vulkan:llvmpipe", ...,
  /// optionally with options after commas ("opencl,max_alloc_bytes=4096,k1=vector"; `daa info`
  /// lists each backend's). "auto" (or "") picks $DAA_BACKEND when set, else the fastest
  /// available backend.
  static Context open(std::string_view spec = "auto");

  Context(Context&&) noexcept;
  Context& operator=(Context&&) noexcept;
  ~Context();

  /// The backend's registry name, e.g. "reference".
  std::string backend_name() const;
  /// The device this context runs on.
  DeviceInfo device() const;
  /// False once the device has been lost; every later call then throws ErrorCategory::device.
  bool usable() const;
  /// Device bytes held now and at peak (for memory budgets and the benchmark).
  MemoryStats memory_stats() const;
  /// Starts a new peak measurement from the current level.
  void reset_peak_memory();

  // ---- device-resident images
  /// A new uninitialised device image.
  Image create_image(PixelType type, int width, int height);
  /// Copies host pixels to a new device image (f32 pixels must be finite).
  Image upload(ConstImageView src);
  /// Copies host pixels into an existing device image of the same type and size.
  void upload(ConstImageView src, Image& dst);
  /// Copies a device image into caller memory of the same type and size.
  void download(const Image& src, ImageView dst);
  /// Copies a device image into a new host image.
  HostImage download(const Image& src);

  // ---- K1
  /// M+ and M- of `in`, each of the input's pixel type.
  MorphMaps morph(const Image& in, const MorphParams& params = {});
  /// Same into existing images (same type and size as `in`).
  void morph(const Image& in, Image& bright, Image& dark, const MorphParams& params = {});

  // ---- K2
  /// Candidates of one response map in SPEC order, at most params.max_count. `mask`, if
  /// given, is a u8 image of the map's size.
  std::vector<Candidate> select(const Image& response, Polarity polarity, const SelectParams& params = {},
                                const Image* mask = nullptr);

  // ---- K3
  /// Templates for `params`, made once and reused for every call.
  FitPlan make_fit_plan(const FitParams& params = {});
  /// Fits one window around each position (positions must lie inside the frame).
  std::vector<Fit> fit(const Image& frame, std::span<const Point> at, const FitPlan& plan);
  std::vector<Fit> fit(const Image& frame, std::span<const Point> at, const FitParams& params = {});
  std::vector<Fit> fit(const Image& frame, std::span<const Candidate> at, const FitPlan& plan);

  // ---- K4
  /// Horn-Schunck flow from i1 to i2 (same size and type). `init_u`/`init_v`, if given, are
  /// f32 images of that size holding the initial flow (default zero).
  FlowResult horn_schunck(const Image& i1, const Image& i2, const FlowParams& params = {},
                          const Image* init_u = nullptr, const Image* init_v = nullptr);

  // ---- K5
  /// Coarse-to-fine Horn-Schunck with warping (SPEC K5) from i1 to i2 (same size and type);
  /// u, v in level-0 pixels per frame. Makes a plan for this one call.
  FlowResult horn_schunck_pyramid(const Image& i1, const Image& i2, const PyramidFlowParams& params = {});
  /// The same on a plan made for i1's size and type (the frames of a video).
  FlowResult horn_schunck_pyramid(const Image& i1, const Image& i2, PyramidFlowPlan& plan);
  /// A K5 plan for frames of one type and size.
  PyramidFlowPlan make_pyramid_flow_plan(PixelType type, int width, int height, const PyramidFlowParams& params = {});

  // ---- plans
  /// A K1 -> K2 -> K3 pipeline for one frame size.
  FramePipeline make_pipeline(const PipelineConfig& config);

 private:
  friend struct detail::Access;
  Context() = default;
  std::shared_ptr<detail::ContextState> state_;
  void check_owner(const Image& image, const char* argument) const;
};

}  // namespace daa
