// The three-stage cascade of Dey et al. 2011 (sections 4.1-4.3) over the public API:
// stage 1 K1 + K2 (both polarities, horizon mask) with K3 descriptors from one frame
// pipeline, stage 2 SVM + LUT, stage 3 the tracker. Every stage 1 candidate is reported,
// marked with the highest stage that kept it, so one run gives every stage's ROC.
#include <array>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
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

/// camera_motion: the global shift is measured on a copy of the frame at most this wide, and
/// the tracker takes it from this length up.
constexpr int kShiftWidth = 192;
constexpr double kShakePx = 1.0;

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
  /// camera_motion: this frame's first pyramid level at most 192 px wide (else the coarsest;
  /// empty with one level); below, the last frame's small copy and its own reductions.
  cv::Mat shift_level;
  std::vector<cv::Mat> shift_last;
  std::array<double, 2> last_shift{0.0, 0.0};  ///< what camera_shift() returns
  /// camera_motion: the shift (px) of this frame's content against the last frame's; 0 on the first.
  std::array<double, 2> camera_shift(ConstImageView frame);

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
std::array<double, 2> CascadeDetector::camera_shift() const { return impl_->last_shift; }

namespace {

/// camera_motion: levels of the shift's own pyramid (each halved, none under 16 px). From 0,
/// Lucas-Kanade converges for about 2 px on the coarsest, so 4 take about 16 px of the copy
/// (64 px of a 640 px wide frame).
constexpr int kShiftLevels = 4;

// One frame's copy for the shift: the copy and its 2x2 block means, finest first. A 3x3
// median first: a dead pixel is a point that never moves, and its gradients outweigh a
// smooth sky's in the least squares (on the synthesiser's 8 per frame, 3 px read as 0.5).
std::vector<cv::Mat> shift_pyramid(const cv::Mat& small) {
  std::vector<cv::Mat> p(1);
  small.convertTo(p[0], CV_32F);
  cv::medianBlur(p[0], p[0], 3);
  while (static_cast<int>(p.size()) < kShiftLevels && std::min(p.back().cols, p.back().rows) >= 32) {
    cv::Mat half;
    cv::resize(p.back(), half, cv::Size(p.back().cols / 2, p.back().rows / 2), 0, 0, cv::INTER_AREA);
    p.push_back(half);
  }
  return p;
}

// The translation d with cur(x) ~ last(x - d), by Lucas-Kanade on the whole image, coarse to
// fine: linearise, solve the 2x2 normal equations, warp, repeat. Phase correlation was tried
// first: on a smooth sky the window's envelope outweighs the content and pulled 3-5 px shifts
// to 1-2 px. The equations are damped by 1e-3 of their trace, so an axis the image does not
// measure (a bare horizon along x, a blank sky) stays at 0 rather than at noise.
std::array<double, 2> global_shift(const std::vector<cv::Mat>& last, const std::vector<cv::Mat>& cur) {
  double dx = 0, dy = 0;
  for (int L = static_cast<int>(cur.size()) - 1; L >= 0; --L) {
    if (L + 1 < static_cast<int>(cur.size())) dx *= 2, dy *= 2;
    const cv::Mat& a = last[L];
    const cv::Mat& b = cur[L];
    cv::Mat gx, gy, warped;
    cv::Sobel(b, gx, CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(b, gy, CV_32F, 0, 1, 3, 1.0 / 8);
    for (int it = 0; it < 5; ++it) {
      const int m = 1 + static_cast<int>(std::ceil(std::max(std::abs(dx), std::abs(dy))));
      if (2 * m + 8 > std::min(b.cols, b.rows)) break;  // too far for this level: the next refines
      const cv::Matx23d move(1, 0, dx, 0, 1, dy);
      cv::warpAffine(a, warped, move, a.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      const cv::Rect in(m, m, b.cols - 2 * m, b.rows - 2 * m);
      const cv::Mat t = b(in) - warped(in), x = gx(in), y = gy(in);
      const double xx = x.dot(x), xy = x.dot(y), yy = y.dot(y), xt = x.dot(t), yt = y.dot(t);
      const double damp = 1e-3 * (xx + yy) + 1e-30;
      const double p = xx + damp, q = yy + damp, det = p * q - xy * xy;
      // cur - warped = -grad . step, in the least-squares sense
      const double sx = (xy * yt - q * xt) / det, sy = (xy * xt - p * yt) / det;
      if (!std::isfinite(sx) || !std::isfinite(sy)) return {0.0, 0.0};
      dx += sx, dy += sy;
      if (std::max(std::abs(sx), std::abs(sy)) < 0.01) break;
    }
  }
  return {dx, dy};
}

}  // namespace

std::array<double, 2> CascadeDetector::Impl::camera_shift(ConstImageView frame) {
  // On a copy at most kShiftWidth px wide (a reduced level the pyramid made anyway, else block
  // means of the frame) the shift is that of the scene as a whole, not of a small target, and
  // cheap at any frame size.
  cv::Mat small;
  double f = 1;
  if (!shift_level.empty()) {
    small = shift_level;
    f = static_cast<double>(frame.width) / small.cols;
  } else {
    // Block means over every (k/4)th row: a 16 MP frame is then a quarter read (1.6 ms per
    // frame, 8.6 with every row), and the shift still within 1 px there (0.7 with every row).
    const int k = std::max(1, (frame.width + kShiftWidth - 1) / kShiftWidth);
    const int row_step = std::max(1, std::min(k / 4, frame.height));
    const cv::Mat full = detail::mat_view(frame);
    const cv::Mat rows(full.rows / row_step, full.cols, full.type(), full.data, full.step[0] * row_step);
    cv::resize(rows, small, cv::Size(std::max(1, frame.width / k), std::max(1, frame.height / k)), 0, 0,
               cv::INTER_AREA);
    f = k;
  }
  std::vector<cv::Mat> cur = shift_pyramid(small);
  std::array<double, 2> shift{0.0, 0.0};
  if (!shift_last.empty() && cur[0].size() == shift_last[0].size() && cur.size() == shift_last.size()) {
    const std::array<double, 2> d = global_shift(shift_last, cur);
    shift = {d[0] * f, d[1] * f};
  }
  shift_last = std::move(cur);
  return shift;
}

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
  shift_level = cv::Mat();
  for (std::size_t k = 1; k < levels.size(); ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    reduced = k == 1 ? detail::reduce_level(detail::mat_view(frame), 1.0 / pixel_scale(frame.type))
                     : detail::reduce_level(reduced);
    reduce_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    run(levels[k], ConstImageView(reduced.ptr<float>(), PixelType::f32, reduced.cols, reduced.rows));
    if (params.camera_motion && (shift_level.empty() || shift_level.cols > kShiftWidth)) shift_level = reduced;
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
  std::array<double, 2> shake{0.0, 0.0};
  if (s.params.camera_motion) {
    s.last_shift = s.camera_shift(frame);
    // Below one pixel (a K2 position's own step) a shift is mostly the estimate's noise on a
    // still camera (0.1-0.4 px), and a slow target's velocity would take it in; a steady slow
    // pan is carried by the tracks' own velocities.
    if (std::hypot(s.last_shift[0], s.last_shift[1]) >= kShakePx) shake = s.last_shift;
    clock.lap(out, "camera_motion");
  }
  detail::apply_tracks(out.detections, input_of, s.tracker.update(inputs, shake[0], shake[1]),
                       /*score_from_track=*/true);
  ++s.frame;
  clock.lap(out, "tracker");
  out.ms = clock.total();
  return out;
}

}  // namespace daa
