// Horizon estimator: per column strip, the row that best splits the strip's row means into
// a sky class and a ground class (Otsu's criterion on the profile), kept only where the
// intensity really steps there; then a RANSAC line through the strip points, refitted by
// least squares on its inliers; then the skyline: strips whose step lies above the line (a
// hill, a tree line) are ground from their step. Where no straight line fits (a rolling
// skyline), the steps within skyline_rise of the last horizon's line are the horizon alone.
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>

#include "daa/detect.h"
#include "daa/error.h"
#include "detect_util.h"

namespace daa {

namespace {

struct StripPoint {
  double x, y;
  int strip;
};

struct Line {
  int inliers = 0;
  double intercept = 0, slope = 0;
  double distance(const StripPoint& p) const {
    return std::abs(intercept + slope * p.x - p.y) / std::sqrt(1 + slope * slope);
  }
};

// RANSAC over pairs (deterministic: a seeded sample), refitted by least squares on the
// inliers within `tol`.
Line fit_line(const std::vector<StripPoint>& points, double tol) {
  std::mt19937 rng(12345);
  std::uniform_int_distribution<std::size_t> pick(0, points.size() - 1);
  const std::size_t n = points.size();
  const std::size_t trials = std::min<std::size_t>(n * (n - 1) / 2, 500);
  Line best;
  for (std::size_t t = 0; t < trials; ++t) {
    const std::size_t i = pick(rng), j = pick(rng);
    if (i == j || points[i].x == points[j].x) continue;
    Line l;
    l.slope = (points[j].y - points[i].y) / (points[j].x - points[i].x);
    l.intercept = points[i].y - l.slope * points[i].x;
    for (const auto& p : points)
      if (l.distance(p) <= tol) ++l.inliers;
    if (l.inliers > best.inliers) best = l;
  }
  if (best.inliers == 0) return best;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int k = 0;
  for (const auto& p : points) {
    if (best.distance(p) > tol) continue;
    sx += p.x;
    sy += p.y;
    sxx += p.x * p.x;
    sxy += p.x * p.y;
    ++k;
  }
  const double det = k * sxx - sx * sx;
  if (det > 1e-9) {
    Line ls = best;
    ls.slope = (k * sxy - sx * sy) / det;
    ls.intercept = (sy - ls.slope * sx) / k;
    return ls;
  }
  return best;
}

}  // namespace

Horizon estimate_horizon(ConstImageView frame, const HorizonParams& params, const Horizon& last) {
  if (params.strips < 4 || params.strips > 4096)
    throw Error(ErrorCategory::invalid_argument,
                "HorizonParams::strips = " + std::to_string(params.strips) + ", allowed range [4, 4096]");
  if (!(params.skyline_rise >= 0.0 && params.skyline_rise <= 1.0))
    throw Error(ErrorCategory::invalid_argument,
                "HorizonParams::skyline_rise = " + std::to_string(params.skyline_rise) + ", allowed range [0, 1]");
  if (!(params.min_inliers > 0.0 && params.min_inliers <= 1.0))
    throw Error(ErrorCategory::invalid_argument,
                "HorizonParams::min_inliers = " + std::to_string(params.min_inliers) + ", allowed range (0, 1]");
  Horizon none;
  if (frame.width < params.strips || frame.height < 16) return none;
  // Work on a reduced copy (about 256 rows): the boundary needs no more resolution than the
  // inlier distance, and the profile sums stay cheap at 16 MP.
  const cv::Mat full = detail::to_float_mat(frame);
  const double scale = std::min(1.0, 256.0 / frame.height);
  cv::Mat small;
  if (scale < 1.0)
    cv::resize(full, small, cv::Size(), scale, scale, cv::INTER_AREA);
  else
    small = full;
  const int W = small.cols, H = small.rows;
  const int strips = std::min(params.strips, W);
  const int band = std::max(2, H / 32);  // rows each side of the step test
  std::vector<StripPoint> points;
  std::vector<double> mean(H), prefix(H + 1);
  for (int s = 0; s < strips; ++s) {
    const int x0 = s * W / strips, x1 = (s + 1) * W / strips;
    if (x1 <= x0) continue;
    for (int y = 0; y < H; ++y) {
      const float* r = small.ptr<float>(y);
      double acc = 0;
      for (int x = x0; x < x1; ++x) acc += r[x];
      mean[y] = acc / (x1 - x0);
      prefix[y + 1] = prefix[y] + mean[y];
    }
    // Otsu split of the profile: maximise n1 n2 (m1 - m2)^2.
    double best = -1;
    int split = -1;
    for (int y = band; y <= H - band; ++y) {
      const double n1 = y, n2 = H - y;
      const double m1 = prefix[y] / n1, m2 = (prefix[H] - prefix[y]) / n2;
      const double j = n1 * n2 * (m1 - m2) * (m1 - m2);
      if (j > best) {
        best = j;
        split = y;
      }
    }
    if (split < 0) continue;
    // Refine to the sharpest step near the split, and require the step to be real: a smooth
    // sky gradient splits too, but has no step.
    double step = 0;
    int at = split;
    for (int y = std::max(band, split - 2 * band); y <= std::min(H - band, split + 2 * band); ++y) {
      const double above = (prefix[y] - prefix[y - band]) / band;
      const double below = (prefix[y + band] - prefix[y]) / band;
      if (std::abs(above - below) > step) {
        step = std::abs(above - below);
        at = y;
      }
    }
    if (step < params.min_contrast) continue;
    points.push_back({(0.5 * (x0 + x1)) / scale, at / scale, s});
  }
  const int needed = static_cast<int>(std::ceil(params.min_inliers * strips));
  if (static_cast<int>(points.size()) < std::max(2, needed)) return none;
  const double tol = params.inlier_px > 0 ? params.inlier_px : std::max(2.0, 0.01 * frame.height);
  const double rise = params.skyline_rise * frame.height;
  Line line = fit_line(points, tol);
  Horizon h;
  h.line_fits = line.inliers >= needed;
  if (!h.line_fits) {
    // A rolling skyline: the steps within `rise` of the last horizon's line, their own
    // line the fallback. Only after a horizon: in a sky of clouds their edges step in most
    // strips too (IR_AIRPLANE_004), and nothing tells those from a skyline in one frame.
    if (rise <= tol || !last.found) return none;
    Line before;
    before.intercept = last.intercept;
    before.slope = last.slope;
    std::vector<StripPoint> near;
    for (const auto& p : points)
      if (before.distance(p) <= rise) near.push_back(p);
    if (static_cast<int>(near.size()) < std::max(2, needed)) return none;
    points = std::move(near);
    line = fit_line(points, rise);
  }
  h.found = true;
  h.intercept = line.intercept;
  h.slope = line.slope;
  if (rise <= tol) return h;
  std::vector<double> skyline(strips, std::nan(""));
  bool any = false;
  for (const auto& p : points) {
    const double above = line.intercept + line.slope * p.x - p.y;  // rows above the line
    if (h.line_fits ? (above > tol && above <= rise) : line.distance(p) <= rise) {
      skyline[p.strip] = p.y;
      any = true;
    }
  }
  if (any) {
    h.skyline = std::move(skyline);
    h.skyline_width = frame.width;
  }
  return h;
}

HostImage horizon_mask(const Horizon& horizon, int width, int height, int margin) {
  if (margin < 0)
    throw Error(ErrorCategory::invalid_argument, "horizon_mask: margin = " + std::to_string(margin) + ", must be >= 0");
  HostImage mask(PixelType::u8, width, height);
  for (int y = 0; y < height; ++y) {
    auto* r = mask.row<std::uint8_t>(y);
    for (int x = 0; x < width; ++x) r[x] = (!horizon.found || y < horizon.row(x) - margin) ? 255 : 0;
  }
  return mask;
}

}  // namespace daa
