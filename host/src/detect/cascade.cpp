// The three-stage cascade of Dey et al. 2011 (sections 4.1-4.3) over the public API:
// stage 1 K1 + K2 (both polarities, horizon mask) with K3 descriptors from one frame
// pipeline, stage 2 SVM + LUT, stage 3 the tracker. Every stage 1 candidate is reported,
// marked with the highest stage that kept it, so one run gives every stage's ROC.
#include <chrono>
#include <cmath>
#include <optional>
#include <string>

#include "daa/detect.h"
#include "daa/error.h"
#include "detect_util.h"

namespace daa {

const char* to_string(DetectionKind kind) {
  switch (kind) {
    case DetectionKind::bright:
      return "bright";
    case DetectionKind::dark:
      return "dark";
    case DetectionKind::motion:
      return "motion";
  }
  return "?";
}

struct CascadeDetector::Impl {
  Context& ctx;
  CascadeModel model;
  CascadeParams params;
  Tracker tracker;
  std::optional<FramePipeline> pipeline;
  Image mask;
  Horizon horizon;
  FrameResult last;
  int frame = 0;
  int width = 0, height = 0;
  PixelType type = PixelType::u8;

  Impl(Context& c, CascadeModel m, const CascadeParams& p)
      : ctx(c), model(std::move(m)), params(p), tracker(p.tracker, p.dead_pixels) {
    if (p.horizon_every < 1)
      throw Error(ErrorCategory::invalid_argument,
                  "CascadeParams::horizon_every = " + std::to_string(p.horizon_every) + ", must be >= 1");
    if (!std::isfinite(p.p_min)) throw Error(ErrorCategory::invalid_argument, "CascadeParams::p_min must be finite");
  }
};

CascadeDetector::CascadeDetector(Context& context, CascadeModel model, const CascadeParams& params)
    : impl_(std::make_unique<Impl>(context, std::move(model), params)) {}
CascadeDetector::~CascadeDetector() = default;
CascadeDetector::CascadeDetector(CascadeDetector&&) noexcept = default;
const FrameResult& CascadeDetector::last_stage1() const { return impl_->last; }
const Horizon& CascadeDetector::horizon() const { return impl_->horizon; }
const Tracker& CascadeDetector::tracker() const { return impl_->tracker; }

FrameDetections CascadeDetector::process(ConstImageView frame) {
  Impl& s = *impl_;
  detail::StageClock clock;
  if (!s.pipeline) {
    PipelineConfig cfg;
    cfg.width = frame.width;
    cfg.height = frame.height;
    cfg.type = frame.type;
    cfg.morph = s.params.morph;
    cfg.select = s.params.select;
    cfg.fit = s.params.fit;
    s.pipeline = s.ctx.make_pipeline(cfg);
    s.width = frame.width;
    s.height = frame.height;
    s.type = frame.type;
  } else if (frame.width != s.width || frame.height != s.height || frame.type != s.type) {
    throw Error(ErrorCategory::invalid_argument,
                "frame " + std::to_string(s.frame) + " is " + to_string(frame.type) + " " +
                    std::to_string(frame.width) + "x" + std::to_string(frame.height) + ", the sequence started as " +
                    to_string(s.type) + " " + std::to_string(s.width) + "x" + std::to_string(s.height));
  }
  if (s.params.use_horizon && s.frame % s.params.horizon_every == 0) {
    s.horizon = estimate_horizon(frame, s.params.horizon);
    const HostImage m = horizon_mask(s.horizon, s.width, s.height, s.params.horizon.margin);
    if (s.mask.valid())
      s.ctx.upload(m, s.mask);
    else
      s.mask = s.ctx.upload(m);
  }
  FrameDetections out;
  clock.lap(out, "horizon");  // the plan on the first frame, the horizon and its mask
  s.last = s.pipeline->run(frame, s.mask.valid() ? &s.mask : nullptr);
  const StageTimes& kt = s.last.times;
  // The pipeline's own stages, then what the call spent outside them.
  for (const auto& [name, ms] :
       {std::pair{"upload", kt.upload_ms}, std::pair{"morph", kt.morph_ms}, std::pair{"select", kt.select_ms},
        std::pair{"fit", kt.fit_ms}, std::pair{"merge", kt.merge_ms}})
    out.stages.push_back({name, ms});
  clock.lap(out, "pipeline_other", kt.total_ms);

  out.frame = s.frame;
  out.width = s.width;
  out.height = s.height;
  const int r = s.params.fit.r;
  std::vector<TrackInput> inputs;
  std::vector<std::size_t> input_of;
  for (std::size_t i = 0; i < s.last.candidates.size(); ++i) {
    const Candidate& c = s.last.candidates[i];
    const Fit& f = s.last.fits[i];
    Detection d;
    // The fit's centre (u0, v0) is relative to the window centre, in [-r, r].
    d.x = c.x + (std::abs(f.u0) <= r ? f.u0 : 0);
    d.y = c.y + (std::abs(f.v0) <= r ? f.v0 : 0);
    const double sx = std::isfinite(f.descriptor[2]) ? f.descriptor[2] : 1.0;
    const double sy = std::isfinite(f.descriptor[3]) ? f.descriptor[3] : 1.0;
    const double hw = std::max(1.5, 2.0 * sx), hh = std::max(1.5, 2.0 * sy);
    d.box = {d.x - hw, d.y - hh, 2 * hw, 2 * hh};
    d.kind = c.polarity == Polarity::bright ? DetectionKind::bright : DetectionKind::dark;
    d.response = c.response;
    d.score = c.response;
    d.stage = 1;
    d.above_horizon = !s.horizon.found || d.y < s.horizon.row(d.x);
    if (s.model.trained()) {
      d.llr = s.model.llr(f.descriptor);
      if (d.llr >= s.params.p_min) d.stage = 2;
    } else {
      d.stage = 2;  // no model: stage 2 keeps everything
    }
    if (d.stage == 2) d.score = d.llr;
    {
      TrackInput in;
      in.primary = d.stage == 2;
      in.x = d.x;
      in.y = d.y;
      in.llr = d.llr;
      if (s.model.trained()) in.descriptor = s.model.features(f.descriptor);
      inputs.push_back(std::move(in));
      input_of.push_back(out.detections.size());
    }
    out.detections.push_back(d);
  }
  clock.lap(out, "classifier");  // descriptors to detections, the model's LLR
  detail::apply_tracks(out.detections, input_of, s.tracker.update(inputs), /*score_from_track=*/true);
  ++s.frame;
  clock.lap(out, "tracker");
  out.ms = clock.total();
  return out;
}

}  // namespace daa
