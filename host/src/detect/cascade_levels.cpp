#include "cascade_levels.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <opencv2/core/utility.hpp>

namespace daa::detail {

namespace {

// SPEC K5 step 2's blur weights exp(-t^2/2), t in [-3, 3], normalised.
std::array<float, 7> blur_weights() {
  std::array<double, 7> g{};
  double sum = 0;
  for (int t = -3; t <= 3; ++t) sum += g[t + 3] = std::exp(-0.5 * t * t);
  std::array<float, 7> w{};
  for (int t = 0; t < 7; ++t) w[t] = static_cast<float>(g[t] / sum);
  return w;
}

// Output rows [y0, y1) of the reduction. Blur and 2x2 mean in one pass, computed only where
// the mean reads: output row y is the mean of blurred rows 2y and min(2y + 1, H - 1), each the
// 7-tap column blur of replicate-clamped input rows; then the same along the row, on a copy
// padded by replication so the inner loops need no clamping.
template <typename T>
void reduce_rows(const cv::Mat& in, float scale, cv::Mat& out, int y0, int y1) {
  static const std::array<float, 7> g = blur_weights();
  const int W = in.cols, H = in.rows;
  std::vector<float> v(static_cast<std::size_t>(W) + 8);
  float* vp = v.data() + 3;  // vp[-3 .. W + 4]
  std::array<float, 7> gv{};
  for (int t = 0; t < 7; ++t) gv[t] = 0.5f * scale * g[t];
  for (int y = y0; y < y1; ++y) {
    const int r0 = 2 * y, r1 = std::min(2 * y + 1, H - 1);
    // One pass per tap over the row buffer (it stays in L1): plain loops the compiler vectorises.
    float* __restrict acc = vp;
    for (int t = 0; t < 7; ++t) {
      const T* __restrict a = in.ptr<T>(std::clamp(r0 + t - 3, 0, H - 1));
      const T* __restrict b = in.ptr<T>(std::clamp(r1 + t - 3, 0, H - 1));
      const float k = gv[t];
      if (t == 0)
        for (int x = 0; x < W; ++x) acc[x] = k * (static_cast<float>(a[x]) + static_cast<float>(b[x]));
      else
        for (int x = 0; x < W; ++x) acc[x] += k * (static_cast<float>(a[x]) + static_cast<float>(b[x]));
    }
    for (int i = 1; i <= 3; ++i) vp[-i] = vp[0];
    for (int i = 0; i < 5; ++i) vp[W + i] = vp[W - 1];
    float* o = out.ptr<float>(y);
    for (int x = 0; x < out.cols; ++x) {
      const int x0 = 2 * x, x1 = std::min(2 * x + 1, W - 1);
      float acc = 0;
      for (int t = 0; t < 7; ++t) acc += g[t] * (vp[x0 + t - 3] + vp[x1 + t - 3]);
      o[x] = 0.5f * acc;
    }
  }
}

}  // namespace

cv::Mat reduce_level(const cv::Mat& level, double scale) {
  const int w = (level.cols + 1) / 2, h = (level.rows + 1) / 2;
  cv::Mat out(h, w, CV_32F);
  const auto rows = [&](const cv::Range& r) {
    const float s = static_cast<float>(scale);
    switch (level.depth()) {
      case CV_8U:
        reduce_rows<std::uint8_t>(level, s, out, r.start, r.end);
        break;
      case CV_16U:
        reduce_rows<std::uint16_t>(level, s, out, r.start, r.end);
        break;
      default:
        reduce_rows<float>(level, s, out, r.start, r.end);
        break;
    }
  };
  // Row bands on the cores: ~60 % of a 16 MP frame's cascade time on one (fps_scales.md).
  cv::parallel_for_(cv::Range(0, h), rows, std::max(1, h / 64));
  return out;
}

Horizon horizon_at_level(const Horizon& horizon, int level) {
  if (!horizon.found || level == 0) return horizon;
  // row0(x0) = i + k x0 with x0 = s xl + o, row0 = s rowl + o  =>  rowl = (i + k o - o) / s + k xl.
  const double s = static_cast<double>(1 << level), o = (s - 1) / 2;
  Horizon h = horizon;
  h.intercept = (horizon.intercept + horizon.slope * o - o) / s;
  for (double& row : h.skyline) row = (row - o) / s;  // NaN stays NaN
  h.skyline_width = horizon.skyline_width / s;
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
