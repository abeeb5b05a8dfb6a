// host/src/pipeline.cpp - the K1 -> K2 -> K3 frame pipeline and the frame stream.
#include <chrono>

#include "../../backends/reference/reference.h"
#include "context_state.h"
#include "daa/context.h"
#include "validate.h"

namespace daa {

namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// The pipeline every backend gets unless it overrides make_pipeline: buffers made once,
/// each frame runs through the backend's own kernels without leaving the device except
/// for the candidate list.
class DefaultPipeline final : public detail::PipelineImpl {
 public:
  DefaultPipeline(detail::Backend& backend, const PipelineConfig& cfg) : backend_(backend) {
    config = cfg;
    frame_ = backend.allocate(cfg.type, cfg.width, cfg.height);
    bright_ = backend.allocate(cfg.type, cfg.width, cfg.height);
    dark_ = backend.allocate(cfg.type, cfg.width, cfg.height);
    templates_ = detail::make_fit_templates(cfg.fit);
    fit_plan_ = backend.make_fit_plan(templates_);
    select_args_ = detail::make_select_args(cfg.type, cfg.select);
  }

  FrameResult run(ConstImageView frame, const detail::Buffer* mask) override {
    using clock = std::chrono::steady_clock;
    FrameResult out;
    const auto t0 = clock::now();
    backend_.upload(frame, *frame_);
    out.times.upload_ms = ms_since(t0);
    auto t = clock::now();
    backend_.morph(*frame_, *bright_, *dark_, config.morph);
    out.times.morph_ms = ms_since(t);
    t = clock::now();
    const double scale = pixel_scale(config.type);
    for (Polarity pol : {Polarity::bright, Polarity::dark}) {
      if ((pol == Polarity::bright && !config.bright) || (pol == Polarity::dark && !config.dark)) continue;
      const auto raw = backend_.select(pol == Polarity::bright ? *bright_ : *dark_, mask, select_args_);
      for (const auto& c : raw) out.candidates.push_back(Candidate{c.x, c.y, c.response / scale, pol});
    }
    out.times.select_ms = ms_since(t);
    t = clock::now();
    std::vector<Point> points;
    points.reserve(out.candidates.size());
    for (const auto& c : out.candidates) points.push_back(Point{c.x, c.y});
    if (!points.empty()) out.fits = backend_.fit(*frame_, points, *templates_, fit_plan_.get());
    out.times.fit_ms = ms_since(t);
    out.times.total_ms = ms_since(t0);
    return out;
  }

  std::size_t device_bytes_beyond_input() const override { return bright_->bytes() + dark_->bytes(); }

 private:
  detail::Backend& backend_;
  std::unique_ptr<detail::Buffer> frame_, bright_, dark_;
  std::shared_ptr<const detail::FitTemplates> templates_;
  std::shared_ptr<const void> fit_plan_;
  detail::SelectArgs select_args_;
};
}  // namespace

namespace detail {
std::unique_ptr<PipelineImpl> make_default_pipeline(Backend& backend, const PipelineConfig& config) {
  return std::make_unique<DefaultPipeline>(backend, config);
}
std::unique_ptr<PipelineImpl> Backend::make_pipeline(const PipelineConfig& config) {
  return make_default_pipeline(*this, config);
}
}  // namespace detail

FramePipeline::FramePipeline() = default;
FramePipeline::FramePipeline(FramePipeline&&) noexcept = default;
FramePipeline& FramePipeline::operator=(FramePipeline&&) noexcept = default;
FramePipeline::~FramePipeline() = default;

const PipelineConfig& FramePipeline::config() const {
  if (!impl_) detail::fail("pipeline is empty (make it with Context::make_pipeline)");
  return impl_->config;
}

const detail::Buffer* FramePipeline::check_frame(ConstImageView frame, const Image* mask) const {
  const PipelineConfig& cfg = config();
  detail::check_view("frame", frame);
  if (frame.type != cfg.type || frame.width != cfg.width || frame.height != cfg.height)
    detail::fail("frame is " + detail::describe(frame) + ", the pipeline was planned for " + to_string(cfg.type) + " " +
                 std::to_string(cfg.width) + "x" + std::to_string(cfg.height));
  detail::check_finite("frame", frame);
  if (mask) {
    if (!mask->valid()) detail::fail("mask is an empty image");
    if (mask->owner_ != owner_) detail::fail("mask belongs to another context");
    if (mask->type() != PixelType::u8 || mask->width() != cfg.width || mask->height() != cfg.height)
      detail::fail("mask is " + std::string(to_string(mask->type())) + " " + std::to_string(mask->width()) + "x" +
                   std::to_string(mask->height()) + ", must be u8 " + std::to_string(cfg.width) + "x" +
                   std::to_string(cfg.height));
  }
  if (!owner_->backend->usable())
    throw Error(ErrorCategory::device, "context '" + owner_->name + "' has lost its device; open a new context");
  return mask ? mask->buffer_.get() : nullptr;
}

namespace {
// The float64 end of K3 (refine > 0), the host's for every backend that does not refine:
// from the grid cells, on the caller's frame. Its time is part of the fit stage.
void finish_fits(const detail::PipelineImpl& impl, ConstImageView frame, FrameResult& r) {
  if (!impl.refine_templates || r.fits.empty()) return;
  const auto t = std::chrono::steady_clock::now();
  reference::refine_fits(frame, r.fits, *impl.refine_templates);
  const double ms = ms_since(t);
  r.times.fit_ms += ms;
  r.times.total_ms += ms;
}
}  // namespace

FrameResult FramePipeline::run(ConstImageView frame, const Image* mask) {
  const detail::Buffer* m = check_frame(frame, mask);
  FrameResult r = impl_->run(frame, m);
  finish_fits(*impl_, frame, r);
  return r;
}

std::size_t FramePipeline::device_bytes_beyond_input() const {
  config();
  return impl_->device_bytes_beyond_input();
}

FramePipeline Context::make_pipeline(const PipelineConfig& config) {
  detail::check_size("config.width", config.width, "config.height", config.height);
  if (config.type != PixelType::u8 && config.type != PixelType::u16 && config.type != PixelType::f32)
    detail::fail("config.type = " + std::to_string(static_cast<int>(config.type)) + " is not a pixel type");
  detail::check_params(config.morph);
  detail::check_params(config.select);
  detail::check_params(config.fit);
  if (!config.bright && !config.dark) detail::fail("config: at least one of bright and dark must be selected");
  FramePipeline p;
  p.impl_ = state_->backend->make_pipeline(config);
  if (config.fit.refine > 0 && !state_->backend->refines_fits())
    p.impl_->refine_templates = detail::make_fit_templates(config.fit);
  p.owner_ = state_;
  return p;
}

FrameStream::FrameStream(FramePipeline& pipeline, const Image* mask) : pipeline_(pipeline), mask_(mask) {
  pipeline_.config();
}

FrameStream::~FrameStream() {
  try {
    finish();
  } catch (...) {
    // Results nobody collected are dropped with the stream; their errors too.
  }
}

std::future<FrameResult> FrameStream::submit(ConstImageView frame) {
  // Bad input is reported at once; what the device does with the frame arrives through
  // the future, in submission order.
  const detail::Buffer* m = pipeline_.check_frame(frame, mask_);
  std::future<FrameResult> f = pipeline_.impl_->submit(frame, m);
  if (!pipeline_.impl_->refine_templates) return f;
  // Finished where the result is taken (the caller keeps the frame until then).
  const detail::PipelineImpl* impl = pipeline_.impl_.get();
  return std::async(std::launch::deferred, [impl, frame, f = std::move(f)]() mutable {
    FrameResult r = f.get();
    finish_fits(*impl, frame, r);
    return r;
  });
}

void FrameStream::finish() { pipeline_.impl_->finish(); }

}  // namespace daa
