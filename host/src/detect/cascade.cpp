// The three-stage cascade of Dey et al. 2011 (sections 4.1-4.3) over the public API:
// stage 1 K1 + K2 (both polarities, horizon mask) with K3 descriptors from one frame
// pipeline, stage 2 SVM + LUT, stage 3 the tracker. Every stage 1 candidate is reported,
// marked with the highest stage that kept it, so one run gives every stage's ROC.
#include <chrono>
#include <cmath>
#include <optional>
#include <string>

#include "cascade_levels.h"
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

struct DAA_LOCAL CascadeDetector::Impl {
  /// One level of the scale pyramid: level 0 is the frame, level L its f32 reduction by 2^L.
  struct Level {
    int width = 0, height = 0;  ///< SPEC K5 step 3's sizes: ceil of half the level above
    std::optional<FramePipeline> pipeline;
    Image mask;
    FrameResult result;
  };
  Context& ctx;
  CascadeModel model;
  CascadeParams params;
  Tracker tracker;
  std::vector<Level> levels;
  Horizon horizon;
  /// The frame's detections' candidates and fits, in order (positions in frame pixels; a fit
  /// of a reduced level keeps that level's descriptor), and the level each came from.
  FrameResult last;
  std::vector<int> last_levels;
  int frame = 0;
  int width = 0, height = 0;
  PixelType type = PixelType::u8;

  Impl(Context& c, CascadeModel m, const CascadeParams& p)
      : ctx(c), model(std::move(m)), params(p), tracker(p.tracker, p.dead_pixels) {
    if (p.horizon_every < 1)
      throw Error(ErrorCategory::invalid_argument,
                  "CascadeParams::horizon_every = " + std::to_string(p.horizon_every) + ", must be >= 1");
    if (!std::isfinite(p.p_min)) throw Error(ErrorCategory::invalid_argument, "CascadeParams::p_min must be finite");
    if (p.scales < 1 || p.scales > 8)
      throw Error(ErrorCategory::invalid_argument,
                  "CascadeParams::scales = " + std::to_string(p.scales) + ", allowed range [1, 8]");
  }
  void run_levels(ConstImageView frame, FrameDetections& out, detail::StageClock& clock);
};

CascadeDetector::CascadeDetector(Context& context, CascadeModel model, const CascadeParams& params)
    : impl_(std::make_unique<Impl>(context, std::move(model), params)) {}
CascadeDetector::~CascadeDetector() = default;
CascadeDetector::CascadeDetector(CascadeDetector&&) noexcept = default;
const FrameResult& CascadeDetector::last_stage1() const { return impl_->last; }
const Horizon& CascadeDetector::horizon() const { return impl_->horizon; }
const Tracker& CascadeDetector::tracker() const { return impl_->tracker; }

// Stage 1 on every level: the pipelines, the reductions between them, then (with more than
// one level) the merge of each place's candidates into `last`.
void CascadeDetector::Impl::run_levels(ConstImageView frame, FrameDetections& out, detail::StageClock& clock) {
  StageTimes sum;
  double reduce_ms = 0;
  const auto add = [&sum](const StageTimes& t) {
    sum.upload_ms += t.upload_ms, sum.morph_ms += t.morph_ms, sum.select_ms += t.select_ms;
    sum.fit_ms += t.fit_ms, sum.merge_ms += t.merge_ms, sum.total_ms += t.total_ms;
  };
  const auto run = [](Level& l, ConstImageView image) {
    l.result = l.pipeline->run(image, l.mask.valid() ? &l.mask : nullptr);
  };
  run(levels[0], frame);
  add(levels[0].result.times);
  cv::Mat reduced;
  for (std::size_t k = 1; k < levels.size(); ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    reduced = k == 1 ? detail::reduce_level(detail::mat_view(frame), 1.0 / pixel_scale(frame.type))
                     : detail::reduce_level(reduced);
    reduce_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    run(levels[k], ConstImageView(reduced.ptr<float>(), PixelType::f32, reduced.cols, reduced.rows));
    add(levels[k].result.times);
  }
  // The pipelines' own stages (summed over levels), then what the calls spent outside them.
  for (const auto& [name, ms] :
       {std::pair{"upload", sum.upload_ms}, std::pair{"morph", sum.morph_ms}, std::pair{"select", sum.select_ms},
        std::pair{"fit", sum.fit_ms}, std::pair{"merge", sum.merge_ms}})
    out.stages.push_back({name, ms});
  if (levels.size() > 1) out.stages.push_back({"reduce", reduce_ms});
  clock.lap(out, "pipeline_other", sum.total_ms + reduce_ms);
  if (levels.size() == 1) {
    last = std::move(levels[0].result);
    last_levels.assign(last.candidates.size(), 0);
    return;
  }
  std::vector<detail::LevelCandidate> all;
  for (std::size_t k = 0; k < levels.size(); ++k) {
    const FrameResult& r = levels[k].result;
    for (std::size_t i = 0; i < r.candidates.size(); ++i) {
      const Candidate& c = r.candidates[i];
      const int level = static_cast<int>(k);
      all.push_back({detail::to_level0(c.x, level), detail::to_level0(c.y, level), level, i, c.response, c.polarity,
                     detail::place_reach(r.fits[i], params.morph.w, params.select.radius)});
    }
  }
  last = FrameResult{};
  last.times = sum;
  last_levels.clear();
  for (const std::size_t i : detail::merge_levels(all)) {
    const detail::LevelCandidate& m = all[i];
    last.candidates.push_back(levels[m.level].result.candidates[m.index]);
    last.fits.push_back(levels[m.level].result.fits[m.index]);
    last_levels.push_back(m.level);
  }
  clock.lap(out, "scale_merge");
}

FrameDetections CascadeDetector::process(ConstImageView frame) {
  Impl& s = *impl_;
  detail::StageClock clock;
  if (s.levels.empty()) {
    PipelineConfig cfg;
    cfg.width = frame.width;
    cfg.height = frame.height;
    cfg.type = frame.type;
    cfg.morph = s.params.morph;
    cfg.select = s.params.select;
    cfg.fit = s.params.fit;
    const int count = s.params.scales == 1 ? 1 : pyramid_level_count(frame.width, frame.height, s.params.scales);
    s.levels.resize(count);
    for (int k = 0; k < count; ++k) {
      s.levels[k].width = cfg.width;
      s.levels[k].height = cfg.height;
      s.levels[k].pipeline = s.ctx.make_pipeline(cfg);
      cfg.width = (cfg.width + 1) / 2;
      cfg.height = (cfg.height + 1) / 2;
      cfg.type = PixelType::f32;
    }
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
    s.horizon = estimate_horizon(frame, s.params.horizon, s.horizon);
    for (std::size_t k = 0; k < s.levels.size(); ++k) {
      Impl::Level& l = s.levels[k];
      const int scale = 1 << k;
      const HostImage m = horizon_mask(detail::horizon_at_level(s.horizon, static_cast<int>(k)), l.width, l.height,
                                       (s.params.horizon.margin + scale - 1) / scale);
      if (l.mask.valid())
        s.ctx.upload(m, l.mask);
      else
        l.mask = s.ctx.upload(m);
    }
  }
  FrameDetections out;
  clock.lap(out, "horizon");  // the plans on the first frame, the horizon and its masks
  s.run_levels(frame, out, clock);

  out.frame = s.frame;
  out.width = s.width;
  out.height = s.height;
  const int r = s.params.fit.r;
  std::vector<TrackInput> inputs;
  std::vector<std::size_t> input_of;
  for (std::size_t i = 0; i < s.last.candidates.size(); ++i) {
    Candidate& c = s.last.candidates[i];
    Fit& f = s.last.fits[i];
    const int level = s.last_levels[i];
    const double scale = static_cast<double>(1 << level);
    Detection d;
    // The fit's centre (u0, v0) is relative to the window centre, in [-r, r]; both in the
    // level's pixels, mapped to the frame's.
    d.x = detail::to_level0(c.x + (std::abs(f.u0) <= r ? f.u0 : 0), level);
    d.y = detail::to_level0(c.y + (std::abs(f.v0) <= r ? f.v0 : 0), level);
    const double sx = std::isfinite(f.descriptor[2]) ? f.descriptor[2] : 1.0;
    const double sy = std::isfinite(f.descriptor[3]) ? f.descriptor[3] : 1.0;
    const double hw = std::max(1.5, 2.0 * sx) * scale, hh = std::max(1.5, 2.0 * sy) * scale;
    d.box = {d.x - hw, d.y - hh, 2 * hw, 2 * hh};
    d.level = level;
    if (level > 0) {  // last_stage1() in frame pixels
      c.x = f.x = static_cast<int>(std::lround(detail::to_level0(c.x, level)));
      c.y = f.y = static_cast<int>(std::lround(detail::to_level0(c.y, level)));
    }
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
      in.quantum = scale;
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
