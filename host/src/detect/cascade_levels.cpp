#include "cascade_levels.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/imgproc.hpp>

namespace daa::detail {

cv::Mat reduce_level(const cv::Mat& level) {
  // SPEC K5 step 2's blur: weights exp(-t^2/2) for t in [-3, 3], normalised (OpenCV's
  // Gaussian kernel for an explicit sigma is this formula), replicate border.
  cv::Mat blurred;
  cv::GaussianBlur(level, blurred, cv::Size(7, 7), 1.0, 1.0, cv::BORDER_REPLICATE);
  const int w = (level.cols + 1) / 2, h = (level.rows + 1) / 2;
  cv::Mat out(h, w, CV_32F);
  for (int y = 0; y < h; ++y) {
    const float* r0 = blurred.ptr<float>(2 * y);
    const float* r1 = blurred.ptr<float>(std::min(2 * y + 1, level.rows - 1));
    float* o = out.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const int x1 = std::min(2 * x + 1, level.cols - 1);
      o[x] = 0.25f * (r0[2 * x] + r0[x1] + r1[2 * x] + r1[x1]);
    }
  }
  return out;
}

Horizon horizon_at_level(const Horizon& horizon, int level) {
  if (!horizon.found || level == 0) return horizon;
  // row0(x0) = i + k x0 with x0 = s xl + o, row0 = s rowl + o  =>  rowl = (i + k o - o) / s + k xl.
  const double s = static_cast<double>(1 << level), o = (s - 1) / 2;
  Horizon h = horizon;
  h.intercept = (horizon.intercept + horizon.slope * o - o) / s;
  return h;
}

double place_reach(const Fit& fit, int w, int q) {
  const double sigma = std::max(fit.descriptor[2], fit.descriptor[3]);
  const double lo = w + 0.5, hi = std::max<double>(q, lo);
  return std::isfinite(sigma) ? std::clamp(3 * sigma, lo, hi) : lo;
}

std::vector<std::size_t> merge_levels(const std::vector<LevelCandidate>& all) {
  // Strongest first; on a tie the finer level, then K2's own order (y, x).
  std::vector<std::size_t> order(all.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const LevelCandidate &ca = all[a], &cb = all[b];
    if (ca.response != cb.response) return ca.response > cb.response;
    if (ca.level != cb.level) return ca.level < cb.level;
    return ca.y != cb.y ? ca.y < cb.y : ca.x < cb.x;
  });
  std::vector<std::size_t> kept;
  for (const std::size_t i : order) {
    const LevelCandidate& c = all[i];
    bool taken = false;
    for (const std::size_t k : kept) {
      const LevelCandidate& o = all[k];
      if (o.polarity != c.polarity || o.level == c.level) continue;
      const LevelCandidate& coarse = o.level > c.level ? o : c;
      const double reach = coarse.reach * static_cast<double>(1 << coarse.level);
      const double dx = o.x - c.x, dy = o.y - c.y;
      if (dx * dx + dy * dy <= reach * reach) {
        taken = true;
        break;
      }
    }
    if (!taken) kept.push_back(i);
  }
  // Bright before dark, each strongest first (K2's order over all levels).
  std::stable_sort(kept.begin(), kept.end(), [&](std::size_t a, std::size_t b) {
    return all[a].polarity == Polarity::bright && all[b].polarity != Polarity::bright;
  });
  return kept;
}

}  // namespace daa::detail
