// Horizon estimator: per column strip, the row that best splits the strip's row means into
// a sky class and a ground class (Otsu's criterion on the profile), kept only where the
// intensity really steps there; then a RANSAC line through the strip points, refitted by
// least squares on its inliers.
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
};

}  // namespace

Horizon estimate_horizon(ConstImageView frame, const HorizonParams& params) {
  if (params.strips < 4 || params.strips > 4096)
    throw Error(ErrorCategory::invalid_argument,
                "HorizonParams::strips = " + std::to_string(params.strips) + ", allowed range [4, 4096]");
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
    points.push_back({(0.5 * (x0 + x1)) / scale, at / scale});
  }
  const int needed = static_cast<int>(std::ceil(params.min_inliers * strips));
  if (static_cast<int>(points.size()) < std::max(2, needed)) return none;
  const double tol = params.inlier_px > 0 ? params.inlier_px : std::max(2.0, 0.01 * frame.height);
  // RANSAC over pairs (deterministic: every pair when few, else a seeded sample).
  std::mt19937 rng(12345);
  std::uniform_int_distribution<std::size_t> pick(0, points.size() - 1);
  const std::size_t n = points.size();
  const std::size_t trials = std::min<std::size_t>(n * (n - 1) / 2, 500);
  int best_count = 0;
  double best_a = 0, best_b = 0;
  for (std::size_t t = 0; t < trials; ++t) {
    std::size_t i = pick(rng), j = pick(rng);
    if (i == j) continue;
    if (points[i].x == points[j].x) continue;
    const double b = (points[j].y - points[i].y) / (points[j].x - points[i].x);
    const double a = points[i].y - b * points[i].x;
    int count = 0;
    for (const auto& p : points)
      if (std::abs(a + b * p.x - p.y) / std::sqrt(1 + b * b) <= tol) ++count;
    if (count > best_count) {
      best_count = count;
      best_a = a;
      best_b = b;
    }
  }
  if (best_count < needed) return none;
  // Least squares on the inliers.
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int k = 0;
  for (const auto& p : points) {
    if (std::abs(best_a + best_b * p.x - p.y) / std::sqrt(1 + best_b * best_b) > tol) continue;
    sx += p.x;
    sy += p.y;
    sxx += p.x * p.x;
    sxy += p.x * p.y;
    ++k;
  }
  Horizon h;
  h.found = true;
  const double det = k * sxx - sx * sx;
  if (det > 1e-9) {
    h.slope = (k * sxy - sx * sy) / det;
    h.intercept = (sy - h.slope * sx) / k;
  } else {
    h.slope = best_b;
    h.intercept = best_a;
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
