// Horizon estimator: per column strip, the row that best splits the strip's row means into
// a sky class and a ground class (Otsu's criterion on the profile), kept only where the
// intensity really steps there; then a RANSAC line through the strip points, refitted by
// least squares on its inliers; then the skyline: strips whose step lies above the line (a
// hill, a tree line) are ground from their step. Where no straight line fits (a rolling
// skyline), the steps within skyline_rise of the last horizon's line are the horizon alone.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/core/utility.hpp>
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

// Output rows [y0, y1) of the f x f block means of `in` (T pixels, f(I) = value * unit):
// each output row's f input rows summed per column in Acc (exact for integer pixels), then
// each block of f columns; a block cut by the frame's edge is the mean of what it holds.
template <typename T, typename Acc>
void block_means(const cv::Mat& in, int f, double unit, cv::Mat& out, int y0, int y1) {
  const int W = in.cols, H = in.rows;
  std::vector<Acc> column(static_cast<std::size_t>(W));
  for (int y = y0; y < y1; ++y) {
    const int r0 = y * f, r1 = std::min(H, r0 + f);
    std::fill(column.begin(), column.end(), Acc(0));
    for (int r = r0; r < r1; ++r) {
      const T* __restrict p = in.ptr<T>(r);
      Acc* __restrict c = column.data();
      for (int x = 0; x < W; ++x) c[x] += static_cast<Acc>(p[x]);
    }
    float* o = out.ptr<float>(y);
    for (int bx = 0; bx < out.cols; ++bx) {
      const int c0 = bx * f, c1 = std::min(W, c0 + f);
      double sum = 0;
      for (int x = c0; x < c1; ++x) sum += static_cast<double>(column[x]);
      o[bx] = static_cast<float>(sum * unit / (static_cast<double>(r1 - r0) * (c1 - c0)));
    }
  }
}

// The copy the profiles are taken from, about 256 rows, and its scale (reduced px per frame
// px). Up to 512 rows: the frame in f(I), area-resized to 256 rows (OpenCV's INTER_AREA).
// Taller: the means of f x f blocks, f = floor(H / 256) (256-511 rows), read straight from
// the frame's pixels on the cores: converting a 16 MP frame to float first and resizing it
// cost ~100 ms of every estimate.
cv::Mat reduced_copy(ConstImageView frame, double& scale) {
  if (frame.height <= 512) {
    const cv::Mat full = detail::to_float_mat(frame);
    scale = std::min(1.0, 256.0 / frame.height);
    if (scale == 1.0) return full;
    cv::Mat small;
    cv::resize(full, small, cv::Size(), scale, scale, cv::INTER_AREA);
    return small;
  }
  const int f = frame.height / 256;
  scale = 1.0 / f;
  const cv::Mat in = detail::mat_view(frame);
  cv::Mat small((frame.height + f - 1) / f, (frame.width + f - 1) / f, CV_32F);
  const double unit = 1.0 / pixel_scale(frame.type);
  cv::parallel_for_(cv::Range(0, small.rows), [&](const cv::Range& r) {
    switch (frame.type) {
      case PixelType::u8:
        block_means<std::uint8_t, std::int32_t>(in, f, unit, small, r.start, r.end);
        break;
      case PixelType::u16:
        block_means<std::uint16_t, std::int64_t>(in, f, unit, small, r.start, r.end);
        break;
      default:
        block_means<float, double>(in, f, unit, small, r.start, r.end);
        break;
    }
  });
  return small;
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
  if (frame.data == nullptr)
    throw Error(ErrorCategory::invalid_argument, "estimate_horizon: the frame has no pixels (data is null)");
  double scale = 1;
  const cv::Mat small = reduced_copy(frame, scale);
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
  // Column x is 255 in rows y < row(x) - margin: the first `sky[x]` rows (none where the
  // limit is NaN), so the rows below are plain integer compares, in bands on the cores.
  std::vector<std::int32_t> sky(static_cast<std::size_t>(std::max(width, 0)), height);
  if (horizon.found)
    for (int x = 0; x < width; ++x) {
      const double limit = horizon.row(x) - margin;
      sky[x] = limit > 0 ? static_cast<std::int32_t>(std::min<double>(height, std::ceil(limit))) : 0;
    }
  cv::parallel_for_(cv::Range(0, height), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      auto* __restrict r = mask.row<std::uint8_t>(y);
      const std::int32_t* __restrict k = sky.data();
      for (int x = 0; x < width; ++x) r[x] = y < k[x] ? 255 : 0;
    }
  });
  return mask;
}

}  // namespace daa
