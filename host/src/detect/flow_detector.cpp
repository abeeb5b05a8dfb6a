// The optical-flow detector of the IDAAS paper (section 2): K4 between consecutive frames,
// the background's own motion estimated from the flow by a RANSAC affine (or homography)
// fit and removed, the residual motion magnitude thresholded, the mask cleaned by
// morphology and labelled by connected components, objects split at the horizon, and a
// temporal filter (the paper's proposed low-pass filtering) keeping those that persist.
//
// By default the flow is K5 (coarse-to-fine with warping), which measures the background's
// several pixels per frame itself; it runs from the current frame to the previous one, so
// the flow, the residual and the blobs are all in the current frame's coordinates.
// With Flow::single (K4, a small-displacement method) the previous frame is first warped by
// the predicted background motion (the last estimate); K4 then sees only the residual of
// that prediction, the fit corrects it, and the corrected motion predicts the next frame.
// When the correction is large (the first pair, a manoeuvre), the pair is run again.
#include <chrono>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "daa/detect.h"
#include "daa/error.h"
#include "detect_util.h"

namespace daa {

namespace {

HostImage to_host(const cv::Mat& m) {
  HostImage h(PixelType::f32, m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) std::copy(m.ptr<float>(y), m.ptr<float>(y) + m.cols, h.row<float>(y));
  return h;
}

cv::Mat to_mat(const HostImage& h) {
  return cv::Mat(h.height(), h.width(), CV_32F, const_cast<void*>(h.data())).clone();
}

TrackerParams persistence_tracker(const FlowDetectorParams& p) {
  TrackerParams t;
  t.gate_px = p.persist_px;
  t.position_sigma = std::max(1.0, p.persist_px / 2);
  t.descriptor_weight = 0;
  t.min_track_length = p.persist_frames;
  t.max_missed = std::max(0, p.persist_window - p.persist_frames);
  t.stationary_px = 1.0;
  t.stationary_frames = 30;
  t.moving_frames = 5;  // flow blobs move at least 0.6 px/frame (the residual threshold)
  return t;
}

// Background fit samples: the best-textured valid pixel of each grid cell (the flow is only
// determined where the image has gradient), from x to x + (u, v).
void grid_samples(const cv::Mat& valid, const cv::Mat& grad, const cv::Mat& u, const cv::Mat& v, int grid,
                  float min_gradient, std::vector<cv::Point2f>& src, std::vector<cv::Point2f>& dst) {
  const int W = u.cols, H = u.rows;
  src.clear();
  dst.clear();
  for (int y0 = 0; y0 < H; y0 += grid)
    for (int x0 = 0; x0 < W; x0 += grid) {
      float best = min_gradient;  // below this the flow is smoothing, not data
      int bx = -1, by = -1;
      for (int y = y0; y < std::min(H, y0 + grid); ++y)
        for (int x = x0; x < std::min(W, x0 + grid); ++x)
          if (valid.at<std::uint8_t>(y, x) && grad.at<float>(y, x) > best) {
            best = grad.at<float>(y, x);
            bx = x;
            by = y;
          }
      if (bx < 0) continue;
      src.emplace_back(static_cast<float>(bx), static_cast<float>(by));
      dst.emplace_back(bx + u.at<float>(by, bx), by + v.at<float>(by, bx));
    }
}

// The RANSAC fit of the background motion src -> dst (3x3; identity when too few samples).
cv::Mat fit_motion(const std::vector<cv::Point2f>& src, const std::vector<cv::Point2f>& dst,
                   const FlowDetectorParams& p) {
  cv::Mat C = cv::Mat::eye(3, 3, CV_64F);
  if (src.size() < 8) return C;
  const double px = p.ransac_px / p.downscale;
  if (p.motion == FlowDetectorParams::Motion::homography) {
    cv::Mat h = cv::findHomography(src, dst, cv::RANSAC, px);
    if (!h.empty()) C = h;
  } else {
    cv::Mat a = p.motion == FlowDetectorParams::Motion::similarity
                    ? cv::estimateAffinePartial2D(src, dst, cv::noArray(), cv::RANSAC, px, 2000, 0.995, 10)
                    : cv::estimateAffine2D(src, dst, cv::noArray(), cv::RANSAC, px, 2000, 0.995, 10);
    if (!a.empty()) a.copyTo(C.rowRange(0, 2));
  }
  return C;
}

// The horizon after the background motion A (prev -> cur, 3x3, in K4 coordinates of a frame
// reduced by `scale`): the line's two end points moved, in frame coordinates.
Horizon moved_horizon(const Horizon& h, const cv::Mat& A, double scale, int width) {
  const double o = (scale - 1) / 2;
  auto move = [&](double x, double y, double& mx, double& my) {
    const double xs = (x - o) / scale, ys = (y - o) / scale;
    const double w = A.at<double>(2, 0) * xs + A.at<double>(2, 1) * ys + A.at<double>(2, 2);
    mx = (A.at<double>(0, 0) * xs + A.at<double>(0, 1) * ys + A.at<double>(0, 2)) / w * scale + o;
    my = (A.at<double>(1, 0) * xs + A.at<double>(1, 1) * ys + A.at<double>(1, 2)) / w * scale + o;
  };
  double x0, y0, x1, y1;
  move(0, h.row(0), x0, y0);
  move(width - 1, h.row(width - 1), x1, y1);
  if (!(std::abs(x1 - x0) > 1)) return h;  // turned a quarter: keep the last line
  Horizon m = h;
  m.slope = (y1 - y0) / (x1 - x0);
  m.intercept = y0 - m.slope * x0;
  if (h.skyline.empty()) return m;
  // The skyline's strip tops moved, then read back at each strip's centre (linearly between
  // the moved tops; NaN, the line, where none moved on both sides).
  const std::size_t n = h.skyline.size();
  std::vector<std::pair<double, double>> moved;  // (x, row), sorted by x
  for (std::size_t i = 0; i < n; ++i) {
    if (std::isnan(h.skyline[i])) continue;
    double mx, my;
    move((i + 0.5) * h.skyline_width / n, h.skyline[i], mx, my);
    moved.emplace_back(mx, my);
  }
  std::sort(moved.begin(), moved.end());
  for (std::size_t i = 0; i < n; ++i) {
    const double x = (i + 0.5) * h.skyline_width / n;
    m.skyline[i] = std::nan("");
    const auto right = std::lower_bound(moved.begin(), moved.end(), std::make_pair(x, -1e300));
    if (right == moved.end() || right == moved.begin()) continue;
    const auto left = right - 1;
    if (right->first - left->first > 2.0 * h.skyline_width / n) continue;  // a gap: the line holds
    const double t = (x - left->first) / std::max(1e-9, right->first - left->first);
    m.skyline[i] = left->second + t * (right->second - left->second);
  }
  return m;
}

}  // namespace

struct DAA_LOCAL FlowDetector::Impl {
  Context& ctx;
  FlowDetectorParams params;
  Tracker persist;
  cv::Mat prev;                                  ///< previous frame at K4 resolution, f(I)
  cv::Mat predict = cv::Mat::eye(3, 3, CV_64F);  ///< background motion prev -> cur, K4 coordinates
  cv::Mat last = cv::Mat::eye(3, 3, CV_64F);
  Horizon horizon;
  int frame = 0, width = 0, height = 0;
  PixelType type = PixelType::u8;
  FlowDetectorParams::Flow flow;  ///< params.flow_method
  std::string flow_note;          ///< empty: every backend runs K5 (kept for flow_note())
  PyramidFlowPlan plan;           ///< K5's buffers, made on the first pair and kept
  bool planned = false;
  Image cur_image, prev_image;  ///< K5's frames on the device, swapped each frame
  float sample_gradient = 0;    ///< params.sample_gradient resolved
  float motion_gradient = 0;    ///< params.motion_gradient resolved
  float residual_core = 0;      ///< params.residual_core_px resolved

  Impl(Context& c, const FlowDetectorParams& p)
      : ctx(c), params(p), persist(persistence_tracker(p)), flow(p.flow_method) {
    auto bad = [](const std::string& what) {
      throw Error(ErrorCategory::invalid_argument, "FlowDetectorParams::" + what);
    };
    if (p.downscale != 1 && p.downscale != 2 && p.downscale != 4)
      bad("downscale = " + std::to_string(p.downscale) + ", must be 1, 2 or 4");
    if (!(p.ransac_px > 0)) bad("ransac_px must be > 0");
    if (p.grid < 2 || p.grid > 512) bad("grid = " + std::to_string(p.grid) + ", allowed range [2, 512]");
    if (!(p.residual_px > 0)) bad("residual_px must be > 0");
    if (!(p.residual_core_px < 0 || p.residual_core_px >= p.residual_px))
      bad("residual_core_px = " + std::to_string(p.residual_core_px) + ", must be >= residual_px (" +
          std::to_string(p.residual_px) + ") or < 0 (automatic)");
    if (!(p.motion_gradient < 1)) bad("motion_gradient = " + std::to_string(p.motion_gradient) + ", must be < 1");
    if (!(p.sample_gradient < 1)) bad("sample_gradient = " + std::to_string(p.sample_gradient) + ", must be < 1");
    if (p.open_px < 0 || p.close_px < 0 || p.open_px > 16 || p.close_px > 16)
      bad("open_px/close_px allowed range [0, 16]");
    if (p.min_area < 1 || p.max_area < p.min_area) bad("min_area/max_area: need 1 <= min_area <= max_area");
    if (!(p.max_elongation == 0 || p.max_elongation >= 1))
      bad("max_elongation = " + std::to_string(p.max_elongation) + ", must be 0 (off) or >= 1");
    if (!(p.halo_ratio == 0 || p.halo_ratio >= 1))
      bad("halo_ratio = " + std::to_string(p.halo_ratio) + ", must be 0 (off) or >= 1");
    if (!(p.halo_px >= 0 && p.halo_px <= 4096))
      bad("halo_px = " + std::to_string(p.halo_px) + ", allowed range [0, 4096]");
    if (p.persist_frames < 1 || p.persist_window < p.persist_frames)
      bad("persist_frames/persist_window: need 1 <= frames <= window");
    if (p.horizon_every < 1) bad("horizon_every must be >= 1");
    if (p.horizon.margin < 0) bad("horizon.margin = " + std::to_string(p.horizon.margin) + ", must be >= 0");
    if (p.flow_method != FlowDetectorParams::Flow::pyramid && p.flow_method != FlowDetectorParams::Flow::single)
      bad("flow_method = " + std::to_string(static_cast<int>(p.flow_method)) + ", must be pyramid or single");
    // K5's coarse levels carry the flow into weak texture, where single-scale K4 only smooths.
    const double automatic = flow == FlowDetectorParams::Flow::pyramid ? 0.008 : 0.02;
    sample_gradient = static_cast<float>(p.sample_gradient < 0 ? automatic : p.sample_gradient);
    const double gate = flow == FlowDetectorParams::Flow::pyramid ? 0.01 : 0.0;
    motion_gradient = static_cast<float>(p.motion_gradient < 0 ? gate : p.motion_gradient);
    const double core = flow == FlowDetectorParams::Flow::pyramid ? std::max(1.0, p.residual_px) : p.residual_px;
    residual_core = static_cast<float>(p.residual_core_px < 0 ? core : p.residual_core_px);
  }
};

FlowDetector::FlowDetector(Context& context, const FlowDetectorParams& params)
    : impl_(std::make_unique<Impl>(context, params)) {}
FlowDetector::~FlowDetector() = default;
FlowDetector::FlowDetector(FlowDetector&&) noexcept = default;
const Horizon& FlowDetector::horizon() const { return impl_->horizon; }
FlowDetectorParams::Flow FlowDetector::flow_used() const { return impl_->flow; }
const std::string& FlowDetector::flow_note() const { return impl_->flow_note; }

std::vector<double> FlowDetector::last_background_motion() const {
  // K4 coordinates -> frame coordinates: x_small = (x - o) / s with o = (s - 1) / 2.
  const double s = impl_->params.downscale, o = (s - 1) / 2;
  const cv::Mat S = (cv::Mat_<double>(3, 3) << 1 / s, 0, -o / s, 0, 1 / s, -o / s, 0, 0, 1);
  const cv::Mat A = S.inv() * impl_->last * S;
  const int rows = (impl_->params.motion == FlowDetectorParams::Motion::homography) ? 3 : 2;
  std::vector<double> r;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < 3; ++j) r.push_back(A.at<double>(i, j) / (rows == 3 ? A.at<double>(2, 2) : 1.0));
  return r;
}

FrameDetections FlowDetector::process(ConstImageView frame) {
  Impl& s = *impl_;
  const FlowDetectorParams& p = s.params;
  detail::StageClock clock;
  if (s.frame == 0) {
    s.width = frame.width;
    s.height = frame.height;
    s.type = frame.type;
  } else if (frame.width != s.width || frame.height != s.height || frame.type != s.type) {
    throw Error(ErrorCategory::invalid_argument,
                "frame " + std::to_string(s.frame) + " is " + to_string(frame.type) + " " +
                    std::to_string(frame.width) + "x" + std::to_string(frame.height) + ", the sequence started as " +
                    to_string(s.type) + " " + std::to_string(s.width) + "x" + std::to_string(s.height));
  }
  cv::Mat cur = detail::to_float_mat(frame);
  if (p.downscale > 1) {
    cv::Mat small;
    cv::resize(cur, small, cv::Size(cur.cols / p.downscale, cur.rows / p.downscale), 0, 0, cv::INTER_AREA);
    cur = small;
  }
  const bool horizon_estimated = p.use_horizon && s.frame % p.horizon_every == 0;
  if (horizon_estimated) s.horizon = estimate_horizon(frame, p.horizon, s.horizon);

  FrameDetections out;
  out.frame = s.frame;
  out.width = s.width;
  out.height = s.height;
  clock.lap(out, "prepare");  // to f(I), downscaled, the horizon
  if (s.prev.empty()) {
    s.prev = cur;
    ++s.frame;
    out.ms = clock.total();
    return out;
  }
  const int W = cur.cols, H = cur.rows;
  const double scale = p.downscale, off = (scale - 1) / 2;
  cv::Mat grad_x, grad_y, grad;
  cv::Sobel(cur, grad_x, CV_32F, 1, 0, 3, 0.125);
  cv::Sobel(cur, grad_y, CV_32F, 0, 1, 3, 0.125);
  cv::magnitude(grad_x, grad_y, grad);
  clock.lap(out, "gradient");

  // The pixels of the current frame whose background comes from inside the previous one
  // under motion M (prev -> cur), a margin off the edges.
  auto valid_under = [&](const cv::Mat& M, int margin) {
    cv::Mat valid, ones(H, W, CV_8U, cv::Scalar(255));
    if (p.motion == FlowDetectorParams::Motion::homography)
      cv::warpPerspective(ones, valid, M, cur.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    else
      cv::warpAffine(ones, valid, M.rowRange(0, 2), cur.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    cv::erode(valid, valid, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin + 1, 2 * margin + 1)));
    cv::rectangle(valid, cv::Rect(0, 0, W, H), cv::Scalar(0), margin);
    return valid;
  };

  // After this block: u, v the flow at the current frame's pixels, C the background motion
  // that flow holds (the residual is measured against it), A the motion prev -> cur.
  cv::Mat u, v, valid, A = s.predict.clone(), C;
  std::vector<cv::Point2f> src, dst;
  if (s.flow == FlowDetectorParams::Flow::pyramid) {
    // K5 from the current frame to the previous one: no pre-warp, K5 carries the motion.
    if (!s.planned) {
      s.plan = s.ctx.make_pyramid_flow_plan(PixelType::f32, W, H, p.pyramid);
      s.prev_image = s.ctx.upload(to_host(s.prev));
      s.cur_image = s.ctx.create_image(PixelType::f32, W, H);
      s.planned = true;
    }
    s.ctx.upload(to_host(cur), s.cur_image);
    const FlowResult fr = s.ctx.horn_schunck_pyramid(s.cur_image, s.prev_image, s.plan);
    std::swap(s.cur_image, s.prev_image);
    u = to_mat(s.ctx.download(fr.u));
    v = to_mat(s.ctx.download(fr.v));
    clock.lap(out, "flow");  // upload, K5, download
    valid = valid_under(s.predict, 4);
    grid_samples(valid, grad, u, v, p.grid, s.sample_gradient, src, dst);
    C = fit_motion(src, dst, p);  // cur -> prev
    A = C.inv();
    if (src.size() < 8) A = s.predict.clone(), C = A.inv();  // no fit: keep the last motion
    clock.lap(out, "background_fit");
  } else {
    const Image i2 = s.ctx.upload(to_host(cur));
    for (int pass = 0; pass < 3; ++pass) {
      cv::Mat warped;
      const cv::Mat M = (p.motion == FlowDetectorParams::Motion::homography) ? A : A.rowRange(0, 2);
      if ((p.motion == FlowDetectorParams::Motion::homography))
        cv::warpPerspective(s.prev, warped, M, cur.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      else
        cv::warpAffine(s.prev, warped, M, cur.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      valid = valid_under(A, 4);
      const Image i1 = s.ctx.upload(to_host(warped));
      FlowParams fp = p.flow;
      fp.want_magnitude = fp.want_mask = false;
      const FlowResult fr = s.ctx.horn_schunck(i1, i2, fp);
      u = to_mat(s.ctx.download(fr.u));
      v = to_mat(s.ctx.download(fr.v));
      clock.lap(out, "flow");  // pre-warp, upload, K4, download (up to 3 passes)
      grid_samples(valid, grad, u, v, p.grid, s.sample_gradient, src, dst);
      C = fit_motion(src, dst, p);
      A = C * A;
      clock.lap(out, "background_fit");
      // Large correction: the prediction was off by more than K4 measures well; run again.
      const double shift =
          std::hypot(C.at<double>(0, 2) + (C.at<double>(0, 0) - 1) * W / 2 + C.at<double>(0, 1) * H / 2,
                     C.at<double>(1, 2) + C.at<double>(1, 0) * W / 2 + (C.at<double>(1, 1) - 1) * H / 2);
      if (shift < 0.15 || pass == 2) break;
    }
  }
  s.last = A;
  s.predict = A;
  // Between estimates the camera moves the horizon (at 4 px/frame of climb a 10-frame-old
  // line is 40 px off and ground counts as sky): carry it by the background motion.
  if (s.horizon.found && !horizon_estimated) s.horizon = moved_horizon(s.horizon, A, scale, s.width);

  // Residual motion: the flow minus the fitted background correction, where valid and, with
  // K5, measured: K5 fills untextured sky with an interpolated flow that is no measurement
  // (K4 on the pre-warp leaves it at the prediction). The texture is the gradient magnitude
  // smoothed over a blob's size, so a blob's flat centre counts with its flanks.
  // On an edge only the flow across it is measured (the aperture problem): along a cloud's
  // straight rim K5's smoothness carries a nearby target's motion, which counted as residual
  // there and was declared (seed 14064026046851744461). So the residual is weighed by the
  // structure tensor J (the gradient's outer product, smoothed the same way):
  // |d|_J = sqrt(d' J d / lambda_max(J)), |d| where the texture has every direction (a blob,
  // a corner), the component across the edge on an edge.
  cv::Mat texture, jxx, jxy, jyy;
  if (s.motion_gradient > 0) {
    cv::GaussianBlur(grad, texture, cv::Size(0, 0), 1.5);
    cv::GaussianBlur(grad_x.mul(grad_x), jxx, cv::Size(0, 0), 1.5);
    cv::GaussianBlur(grad_x.mul(grad_y), jxy, cv::Size(0, 0), 1.5);
    cv::GaussianBlur(grad_y.mul(grad_y), jyy, cv::Size(0, 0), 1.5);
  }
  // The background motion C holds at pixel (x, y), what the residual is measured against.
  const auto background = [&](double x, double y, double& bx, double& by) {
    const double w = (p.motion == FlowDetectorParams::Motion::homography)
                         ? C.at<double>(2, 0) * x + C.at<double>(2, 1) * y + C.at<double>(2, 2)
                         : 1.0;
    bx = (C.at<double>(0, 0) * x + C.at<double>(0, 1) * y + C.at<double>(0, 2)) / w - x;
    by = (C.at<double>(1, 0) * x + C.at<double>(1, 1) * y + C.at<double>(1, 2)) / w - y;
  };
  cv::Mat residual(H, W, CV_32F, cv::Scalar(0)), mask(H, W, CV_8U, cv::Scalar(0));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (!valid.at<std::uint8_t>(y, x)) continue;
      if (s.motion_gradient > 0 && texture.at<float>(y, x) < s.motion_gradient) continue;
      double bx, by;
      background(x, y, bx, by);
      const double dx = u.at<float>(y, x) - bx, dy = v.at<float>(y, x) - by;
      double d = std::hypot(dx, dy);
      if (s.motion_gradient > 0) {
        const double a = jxx.at<float>(y, x), b = jxy.at<float>(y, x), c = jyy.at<float>(y, x);
        const double lambda_max = (a + c) / 2 + std::hypot((a - c) / 2, b);
        d = lambda_max > 0 ? std::sqrt(std::max(0.0, a * dx * dx + 2 * b * dx * dy + c * dy * dy) / lambda_max) : 0;
      }
      const float r = static_cast<float>(d * scale);
      residual.at<float>(y, x) = r;
      if (r > p.residual_px) mask.at<std::uint8_t>(y, x) = 255;
    }
  clock.lap(out, "residual");
  if (p.open_px > 0)
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * p.open_px + 1, 2 * p.open_px + 1)));
  if (p.close_px > 0)
    cv::morphologyEx(mask, mask, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * p.close_px + 1, 2 * p.close_px + 1)));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  // A blob that reaches the edge of the valid region (the frame's margin, or where the
  // background came from outside the previous frame) is not measured whole: K5 fills the
  // rows without data by smoothness, and a strip of residual along that edge was declared
  // (seeds 11999977224328429152 and 13836195864789442258, 10 px/frame). Such a blob waits
  // until it is inside.
  cv::Mat inner;
  cv::erode(valid, inner, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  struct Blob {
    int area = 0, bx = 0, by = 0, bw = 0, bh = 0;
    float peak = 0;
    bool at_edge = false;
    double cx = 0, cy = 0;             ///< residual-weighted centre
    double rx = 0, ry = 0;             ///< mean raw residual (flow minus background), px per frame
    double cxx = 0, cyy = 0, cxy = 0;  ///< second central moments of its pixels
  };
  std::vector<Blob> blobs;
  for (int i = 1; i < n; ++i) {
    Blob b;
    b.area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (b.area < p.min_area || b.area > p.max_area) continue;
    b.bx = stats.at<int>(i, cv::CC_STAT_LEFT), b.by = stats.at<int>(i, cv::CC_STAT_TOP);
    b.bw = stats.at<int>(i, cv::CC_STAT_WIDTH), b.bh = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    // The blob's peak and its residual-weighted centre: the blob drawn at residual_px
    // reaches into the flow K5's smoothness spreads behind a fast target, and its plain
    // centroid then lay 4-6 px off the target (seed 10087239, 10 px/frame). Its second
    // moments give its elongation (below).
    double sum = 0, sum_x = 0, sum_y = 0, mx = 0, my = 0, mxx = 0, mxy = 0, myy = 0;
    for (int y = b.by; y < b.by + b.bh; ++y)
      for (int x = b.bx; x < b.bx + b.bw; ++x)
        if (labels.at<int>(y, x) == i) {
          const float r = residual.at<float>(y, x);
          b.peak = std::max(b.peak, r);
          sum += r;
          sum_x += r * x;
          sum_y += r * y;
          mx += x, my += y, mxx += double(x) * x, mxy += double(x) * y, myy += double(y) * y;
          b.at_edge = b.at_edge || !inner.at<std::uint8_t>(y, x);
          double gx, gy;
          background(x, y, gx, gy);
          b.rx += u.at<float>(y, x) - gx;
          b.ry += v.at<float>(y, x) - gy;
        }
    b.cx = sum_x / sum, b.cy = sum_y / sum;
    b.rx /= b.area, b.ry /= b.area;
    mx /= b.area, my /= b.area;
    // Each pixel a unit square (+1/12): a one-row blob is not infinitely thin.
    b.cxx = mxx / b.area - mx * mx + 1.0 / 12, b.cyy = myy / b.area - my * my + 1.0 / 12;
    b.cxy = mxy / b.area - mx * my;
    blobs.push_back(b);
  }
  const double halo_radius = p.halo_px / scale;  // in K4 pixels
  const auto is_halo = [&](const Blob& b) {
    if (!(p.halo_ratio > 0)) return false;
    const double r = std::hypot(b.rx, b.ry);
    for (const Blob& o : blobs) {
      if (&o == &b || o.peak < p.halo_ratio * b.peak) continue;
      if (std::hypot(o.cx - b.cx, o.cy - b.cy) > halo_radius) continue;
      const double ro = std::hypot(o.rx, o.ry);
      if (r > 0 && ro > 0 && (o.rx * b.rx + o.ry * b.ry) >= 0.8 * r * ro) return true;
    }
    return false;
  };
  std::vector<TrackInput> inputs;
  std::vector<std::size_t> input_of;
  for (const Blob& b : blobs) {
    if (b.peak < s.residual_core || b.at_edge) continue;
    // A moving target's residual is compact: its footprint at two positions, blurred by the
    // texture's smoothing (the clips' truth boxes are <= 1.65:1). Strips 4-7 times longer
    // than wide along weakly textured cloud (residual 1.0-1.3 px, K5's flow off by as much
    // there) were declared on about 1 sequence in 100 at 10 px/frame (seeds
    // 15694937418479488007, 9491411672893910828). At 3, 1 of 960 target sightings at
    // 10 px/frame was lost, and no K5 TP in scripts/eval_flow_detector's scenes and clips.
    if (p.max_elongation > 0) {
      const double half = std::hypot((b.cxx - b.cyy) / 2, b.cxy);
      if ((b.cxx + b.cyy) / 2 + half > p.max_elongation * p.max_elongation * ((b.cxx + b.cyy) / 2 - half)) continue;
    }
    if (is_halo(b)) continue;
    Detection d;
    d.x = b.cx * scale + off;
    d.y = b.cy * scale + off;
    d.box = {b.bx * scale, b.by * scale, b.bw * scale, b.bh * scale};
    d.kind = DetectionKind::motion;
    d.response = d.score = b.peak;
    d.stage = 1;
    // The margin (FlowDetectorParams::horizon.margin): the sky/ground edge is the strongest
    // in the frame, and K5's flow across it misses by ~1 px in the few rows above it.
    d.above_horizon = !s.horizon.found || d.y < s.horizon.row(d.x) - p.horizon.margin;
    if (!d.above_horizon && !p.below_horizon) continue;
    if (d.above_horizon) {
      inputs.push_back({d.x, d.y, {}, 0.0});
      input_of.push_back(out.detections.size());
    }
    out.detections.push_back(d);
  }
  clock.lap(out, "labelling");  // opening, closing, connected components, blobs
  // The flow detector's score stays the motion peak; persistence only confirms.
  detail::apply_tracks(out.detections, input_of, s.persist.update(inputs), /*score_from_track=*/false);
  s.prev = cur;
  ++s.frame;
  clock.lap(out, "persistence");
  out.ms = clock.total();
  return out;
}

}  // namespace daa
