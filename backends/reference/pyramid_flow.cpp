// backends/reference/pyramid_flow.cpp - K5, coarse-to-fine Horn-Schunck with warping (SPEC K5;
// Meinhardt-Llopis, Sanchez, Kondermann, IPOL 2013), written to read like SPEC.
//
// Everything is float64, as K4's reference: this is the truth that float32 backends are
// measured against, and warps amplify rounding. The inner loop is K4's own sweep
// (horn_schunck_sweeps) on the linearised equations of each warp.
#include "pyramid_flow.h"

#include <algorithm>
#include <cmath>

#include "reference.h"

namespace daa::reference {
namespace pyramid {

Field intensities(ConstImageView image) {
  Field f(image.width, image.height);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) f.at(x, y) = intensity(image, x, y);
  return f;
}

std::vector<double> gaussian_weights(double sigma) {
  const int radius = static_cast<int>(std::ceil(3.0 * sigma));
  std::vector<double> w(2 * radius + 1);
  double sum = 0.0;
  for (int t = -radius; t <= radius; ++t) sum += w[t + radius] = std::exp(-t * t / (2.0 * sigma * sigma));
  for (double& x : w) x /= sum;
  return w;
}

Field blur(const Field& in, std::span<const double> weights) {
  const int radius = static_cast<int>(weights.size() / 2);
  Field rows(in.width, in.height), out(in.width, in.height);
  for (int y = 0; y < in.height; ++y)
    for (int x = 0; x < in.width; ++x) {
      double s = 0.0;
      for (int t = -radius; t <= radius; ++t) s += weights[t + radius] * in.clamped(x + t, y);
      rows.at(x, y) = s;
    }
  for (int y = 0; y < in.height; ++y)
    for (int x = 0; x < in.width; ++x) {
      double s = 0.0;
      for (int t = -radius; t <= radius; ++t) s += weights[t + radius] * rows.clamped(x, y + t);
      out.at(x, y) = s;
    }
  return out;
}

Field reduce(const Field& in) {
  Field out((in.width + 1) / 2, (in.height + 1) / 2);
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x)
      out.at(x, y) = 0.25 * (in.clamped(2 * x, 2 * y) + in.clamped(2 * x + 1, 2 * y) + in.clamped(2 * x, 2 * y + 1) +
                             in.clamped(2 * x + 1, 2 * y + 1));
  return out;
}

/// The usual 2x2 bilinear weights at (px, py), replicate outside.
double bilinear(const Field& f, double px, double py) {
  const double x0 = std::floor(px), y0 = std::floor(py);
  const double fx = px - x0, fy = py - y0;
  const int ix = static_cast<int>(x0), iy = static_cast<int>(y0);
  return (1 - fy) * ((1 - fx) * f.clamped(ix, iy) + fx * f.clamped(ix + 1, iy)) +
         fy * ((1 - fx) * f.clamped(ix, iy + 1) + fx * f.clamped(ix + 1, iy + 1));
}

Field prolong(const Field& coarse, int width, int height) {
  Field out(width, height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) out.at(x, y) = 2.0 * bilinear(coarse, (x - 0.5) / 2.0, (y - 0.5) / 2.0);
  return out;
}

void gradient(const Field& b, Field& bx, Field& by) {
  bx = Field(b.width, b.height);
  by = Field(b.width, b.height);
  for (int y = 0; y < b.height; ++y)
    for (int x = 0; x < b.width; ++x) {
      bx.at(x, y) = 0.5 * (b.clamped(x + 1, y) - b.clamped(x - 1, y));
      by.at(x, y) = 0.5 * (b.clamped(x, y + 1) - b.clamped(x, y - 1));
    }
}

/// Keys' cubic convolution kernel with a = -0.5.
double keys(double d) {
  const double a = -0.5;
  d = std::fabs(d);
  if (d <= 1.0) return ((a + 2.0) * d - (a + 3.0)) * d * d + 1.0;
  if (d < 2.0) return ((a * d - 5.0 * a) * d + 8.0 * a) * d - 4.0 * a;
  return 0.0;
}

double bicubic(const Field& f, double px, double py) {
  const double x0 = std::floor(px), y0 = std::floor(py);
  const int ix = static_cast<int>(x0), iy = static_cast<int>(y0);
  double s = 0.0;
  for (int j = -1; j <= 2; ++j) {
    double row = 0.0;
    for (int i = -1; i <= 2; ++i) row += keys(px - (x0 + i)) * f.clamped(ix + i, iy + j);
    s += keys(py - (y0 + j)) * row;
  }
  return s;
}

void warp(const Field& a, const Field& b, const Field& bx, const Field& by, const Field& u, const Field& v, Field& ix,
          Field& iy, Field& it) {
  ix = Field(a.width, a.height);
  iy = Field(a.width, a.height);
  it = Field(a.width, a.height);
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      const double px = x + u.at(x, y), py = y + v.at(x, y);
      const double bw = bicubic(b, px, py);
      ix.at(x, y) = bicubic(bx, px, py);
      iy.at(x, y) = bicubic(by, px, py);
      it.at(x, y) = bw - a.at(x, y) - ix.at(x, y) * u.at(x, y) - iy.at(x, y) * v.at(x, y);
    }
}

}  // namespace pyramid

void horn_schunck_pyramid(ConstImageView i1, ConstImageView i2, ImageView u_out, ImageView v_out,
                          const PyramidFlowParams& p) {
  using namespace pyramid;
  const int w = i1.width, h = i1.height;
  // Step 1: normalise both frames by their common range, then presmooth.
  Field a = intensities(i1), b = intensities(i2);
  double lo = a.values[0], hi = a.values[0];
  for (const Field* f : {&a, &b})
    for (double x : f->values) lo = std::min(lo, x), hi = std::max(hi, x);
  Field u(w, h), v(w, h);
  if (hi > lo) {
    for (Field* f : {&a, &b})
      for (double& x : f->values) x = (x - lo) / (hi - lo);
    if (p.presmooth > 0.0) {
      const std::vector<double> g0 = gaussian_weights(p.presmooth);
      a = blur(a, g0);
      b = blur(b, g0);
    }
    // Step 3: the pyramid, level 0 finest.
    int levels = std::min(w, h) < 16 ? 1 : 1 + static_cast<int>(std::floor(std::log2(std::min(w, h) / 16.0)));
    if (p.levels > 0) levels = std::min(levels, p.levels);
    std::vector<Field> as{a}, bs{b};
    const std::vector<double> g1 = gaussian_weights(1.0);
    for (int s = 1; s < levels; ++s) {
      as.push_back(reduce(blur(as.back(), g1)));
      bs.push_back(reduce(blur(bs.back(), g1)));
    }
    // Steps 4-5: coarse to fine, warps of K4 sweeps at each level.
    FlowParams k4;
    k4.alpha = p.alpha;
    k4.iterations = p.iterations;
    k4.variant = p.variant;
    k4.omega = p.omega;
    Field lu(as.back().width, as.back().height), lv(lu.width, lu.height);
    for (int s = levels - 1; s >= 0; --s) {
      if (s < levels - 1) {
        lu = prolong(lu, as[s].width, as[s].height);
        lv = prolong(lv, as[s].width, as[s].height);
      }
      Field bx, by, ix, iy, it;
      gradient(bs[s], bx, by);
      for (int k = 0; k < p.warps; ++k) {
        warp(as[s], bs[s], bx, by, lu, lv, ix, iy, it);
        horn_schunck_sweeps(ix, iy, it, lu, lv, k4);
      }
    }
    u = std::move(lu);
    v = std::move(lv);
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      u_out.row<float>(y)[x] = static_cast<float>(u.at(x, y));
      v_out.row<float>(y)[x] = static_cast<float>(v.at(x, y));
    }
}

}  // namespace daa::reference
