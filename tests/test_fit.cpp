// K3: the reference against independent facts (planted Gaussians, a brute-force fit with full
// 2-D templates and no separability, Eigen's own Levenberg-Marquardt, hand-computed
// descriptors), then every backend against the reference the way SPEC.md K3 says.
//
// The reference computes in float64 (fit.cpp), so its own rounding (~1e-16 relative on sums
// of <= 225 terms of size <= 1) is far below every tolerance stated here; the tolerances
// below come from the input's quantisation, the float32 arithmetic of a backend, or the model
// error of an off-grid truth, and each says which.
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <unsupported/Eigen/NonLinearOptimization>

#include "backends/reference/reference.h"
#include "harness.h"

namespace daa {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kEps = 1e-6;
constexpr double kF32 = 1.0 / (1 << 24);  // float32 unit roundoff

double tmpl(double x, double y, double sx, double sy) {
  return std::exp(-x * x / (2 * sx * sx) - y * y / (2 * sy * sy)) / (2 * kPi * sx * sy);
}

void store(HostImage& img, int x, int y, double f) {
  f = std::clamp(f, 0.0, 1.0);
  switch (img.type()) {
    case PixelType::u8:
      img.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::lround(f * 255));
      break;
    case PixelType::u16:
      img.at<std::uint16_t>(x, y) = static_cast<std::uint16_t>(std::lround(f * 65535));
      break;
    case PixelType::f32:
      img.at<float>(x, y) = static_cast<float>(f);
      break;
  }
}

double load(const HostImage& img, int x, int y) {
  x = std::clamp(x, 0, img.width() - 1);
  y = std::clamp(y, 0, img.height() - 1);
  switch (img.type()) {
    case PixelType::u8:
      return img.at<std::uint8_t>(x, y) / 255.0;
    case PixelType::u16:
      return img.at<std::uint16_t>(x, y) / 65535.0;
    case PixelType::f32:
      return img.at<float>(x, y);
  }
  return 0;
}

// A frame holding b + s T(x - xc, y - yc; sx, sy) (+ optional Gaussian noise), quantised.
HostImage render(PixelType type, int w, int h, double b, double s, double sx, double sy, double xc, double yc,
                 double noise = 0.0, std::mt19937_64* rng = nullptr) {
  HostImage img(type, w, h);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      store(img, x, y, b + s * tmpl(x - xc, y - yc, sx, sy) + (noise > 0 ? noise * n(*rng) : 0.0));
  return img;
}

FitParams params(int r, int refine = 0, int count = 15) {
  FitParams p;
  p.r = r;
  p.refine = refine;
  p.sigma_count = count;
  return p;
}

Fit ref_fit(const HostImage& img, Point at, const FitParams& p) {
  return reference::fit(img.view(), at, *detail::make_fit_templates(p));
}

// ---------------------------------------------------------------- independent brute force
// Full 2-D templates, uncentred 2x2 normal equations, SSE from residuals, descriptor from the
// SPEC formulas. Shares no code with fit.cpp.
struct Window {
  int r = 0;
  std::vector<double> v;  // [(v+r)*(2r+1) + u+r]
  double at(int u, int vv) const { return v[static_cast<std::size_t>(vv + r) * (2 * r + 1) + u + r]; }
  int count() const { return (2 * r + 1) * (2 * r + 1); }
};

Window window(const HostImage& img, Point at, int r) {
  Window w;
  w.r = r;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u) w.v.push_back(load(img, at.x + u, at.y + v));
  return w;
}

double mean(const Window& w) {
  double s = 0;
  for (double x : w.v) s += x;
  return s / w.count();
}

std::pair<int, int> centre(const Window& w) {
  const double mu = mean(w);
  int bu = -w.r, bv = -w.r;
  double best = -1;
  for (int v = -w.r; v <= w.r; ++v)
    for (int u = -w.r; u <= w.r; ++u)
      if (std::abs(w.at(u, v) - mu) > best) best = std::abs(w.at(u, v) - mu), bu = u, bv = v;
  return {bu, bv};
}

struct Model {
  double b = 0, s = 0, sx = 1, sy = 1;
};

double sse_of(const Window& w, int u0, int v0, const Model& m) {
  double e = 0;
  for (int v = -w.r; v <= w.r; ++v)
    for (int u = -w.r; u <= w.r; ++u) {
      const double d = m.b + m.s * tmpl(u - u0, v - v0, m.sx, m.sy) - w.at(u, v);
      e += d * d;
    }
  return e;
}

Model solve_cell(const Window& w, int u0, int v0, double sx, double sy) {
  Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
  Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
  for (int v = -w.r; v <= w.r; ++v)
    for (int u = -w.r; u <= w.r; ++u) {
      const Eigen::Vector2d row(1.0, tmpl(u - u0, v - v0, sx, sy));
      a += row * row.transpose();
      rhs += row * w.at(u, v);
    }
  const Eigen::Vector2d bs = a.fullPivLu().solve(rhs);
  return {bs[0], bs[1], sx, sy};
}

struct Brute {
  int u0 = 0, v0 = 0, kx = 0, ky = 0;
  Model m;
  double sse = 0, second = 0;  // best and second-best cell SSE
};

Brute brute_fit(const Window& w, const FitParams& p) {
  Brute out;
  std::tie(out.u0, out.v0) = centre(w);
  std::vector<double> all;
  bool first = true;
  for (int kx = 0; kx < p.sigma_count; ++kx)
    for (int ky = 0; ky < p.sigma_count; ++ky) {
      const Model m = solve_cell(w, out.u0, out.v0, p.sigma_min + kx * p.sigma_step, p.sigma_min + ky * p.sigma_step);
      const double e = sse_of(w, out.u0, out.v0, m);
      all.push_back(e);
      if (first || e < out.sse) out.sse = e, out.m = m, out.kx = kx, out.ky = ky, first = false;
    }
  std::sort(all.begin(), all.end());
  out.second = all.size() > 1 ? all[1] : INFINITY;
  return out;
}

std::array<double, kDescriptorSize> descriptor_of(const Window& w, int u0, int v0, const Model& m) {
  // S+ and S- for UL, UR, LL, LR, C.
  double sp[5] = {}, sn[5] = {};
  const int h = w.r / 2;
  for (int v = -w.r; v <= w.r; ++v)
    for (int u = -w.r; u <= w.r; ++u) {
      const double d = m.b + m.s * tmpl(u - u0, v - v0, m.sx, m.sy) - w.at(u, v);
      const bool in[5] = {u < 0 && v<0, u> 0 && v<0, u<0 && v> 0, u> 0 && v > 0, std::abs(u) <= h && std::abs(v) <= h};
      for (int k = 0; k < 5; ++k)
        if (in[k]) (d > 0 ? sp[k] : sn[k]) += std::abs(d);
    }
  const double bd = std::max(std::abs(m.b), kEps);
  auto lg = [&](double s) { return std::log(std::max(s, kEps) / bd); };
  const double spmin = *std::min_element(sp, sp + 5), spmax = *std::max_element(sp, sp + 5);
  const double snmin = *std::min_element(sn, sn + 5), snmax = *std::max_element(sn, sn + 5);
  return {m.b,       m.s,       m.sx,      m.sy,      (bd + std::abs(m.s) / (2 * kPi * m.sx * m.sy)) / bd,
          lg(spmin), lg(spmax), lg(snmin), lg(snmax), lg(sp[0]),
          lg(sp[1]), lg(sp[2]), lg(sp[3]), lg(sp[4]), lg(sn[0]),
          lg(sn[1]), lg(sn[2]), lg(sn[3]), lg(sn[4])};
}

Model model_of(const Fit& f) { return {f.descriptor[0], f.descriptor[1], f.descriptor[2], f.descriptor[3]}; }

std::string describe(const Fit& f) {
  std::string s = "fit at (" + std::to_string(f.x) + "," + std::to_string(f.y) + ") centre (" + std::to_string(f.u0) +
                  "," + std::to_string(f.v0) + ") cell (" + std::to_string(f.sigma_x_index) + "," +
                  std::to_string(f.sigma_y_index) + ") sse " + std::to_string(f.sse) + " desc";
  for (double d : f.descriptor) s += " " + std::to_string(d);
  return s;
}

// ---------------------------------------------------------------- (a) planted grid cells

// Worst-case change of the least-squares (b, s) when every window value moves by at most
// `delta` (quantisation): (b, s) = pinv(A) V is linear, so |d theta_i| <= delta * ||pinv row i||_1.
std::pair<double, double> ls_bound(int r, int u0, int v0, double sx, double sy, double delta) {
  const int n = (2 * r + 1) * (2 * r + 1);
  Eigen::MatrixXd a(n, 2);
  int i = 0;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u, ++i) a(i, 0) = 1.0, a(i, 1) = tmpl(u - u0, v - v0, sx, sy);
  const Eigen::MatrixXd pinv = (a.transpose() * a).inverse() * a.transpose();
  return {delta * pinv.row(0).cwiseAbs().sum(), delta * pinv.row(1).cwiseAbs().sum()};
}

TEST(FitReference, NoiseFreeGridCellsRecovered) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  const int r = 7;
  const FitParams p = params(r);
  std::uniform_int_distribution<int> cell(0, p.sigma_count - 1), off(-r, r);
  std::uniform_real_distribution<double> ub(0.1, 0.4), upeak(0.15, 0.45);
  for (PixelType t : test::kAllTypes)
    for (int trial = 0; trial < 40; ++trial) {
      const int kx = cell(rng), ky = cell(rng), du = off(rng), dv = off(rng);
      const double sx = p.sigma_min + kx * p.sigma_step, sy = p.sigma_min + ky * p.sigma_step;
      const bool dark = trial % 2;
      const double peak = upeak(rng), b = dark ? 1.0 - ub(rng) : ub(rng);
      const double s = (dark ? -peak : peak) * 2 * kPi * sx * sy;
      const HostImage img = render(t, 31, 31, b, s, sx, sy, 15 + du, 15 + dv);
      const Fit f = ref_fit(img, {15, 15}, p);
      SCOPED_TRACE(test::trace("reference", seed,
                               std::string(to_string(t)) + " truth cell (" + std::to_string(kx) + "," +
                                   std::to_string(ky) + ") offset (" + std::to_string(du) + "," + std::to_string(dv) +
                                   ") b " + std::to_string(b) + " s " + std::to_string(s) + "; " + describe(f)));
      EXPECT_EQ(f.u0, du);
      EXPECT_EQ(f.v0, dv);
      // Exact cell for every type: even u8's 1/510 rounding stays below the SSE gap between
      // neighbouring cells for peaks >= 0.15 (0 misses in 2000 u8 draws).
      EXPECT_EQ(f.sigma_x_index, kx);
      EXPECT_EQ(f.sigma_y_index, ky);
      EXPECT_DOUBLE_EQ(f.descriptor[2], sx);
      EXPECT_DOUBLE_EQ(f.descriptor[3], sy);
      // Quantisation of a value in [0, 1]: u8/u16 round to 1/(2*255), 1/(2*65535); f32 to
      // 2^-24 relative (values <= 1), plus 1e-16 for the float64 render.
      const double delta = t == PixelType::u8 ? 0.5 / 255 : t == PixelType::u16 ? 0.5 / 65535 : kF32;
      const auto [db, ds] = ls_bound(r, du, dv, sx, sy, delta);
      EXPECT_LE(std::abs(f.descriptor[0] - b), db * 1.001 + 1e-12);
      EXPECT_LE(std::abs(f.descriptor[1] - s), ds * 1.001 + 1e-12);
      if (t == PixelType::f32) {
        EXPECT_LE(std::abs(f.descriptor[0] - b), 1e-6 * std::abs(b));
        EXPECT_LE(std::abs(f.descriptor[1] - s), 1e-6 * std::abs(s));
      }
    }
}

// ---------------------------------------------------------------- (b) off grid and noisy

struct Truth {
  double b, s, sx, sy, xc, yc;
};

// A noisy off-grid Gaussian near the window centre (sub-pixel centre, sigma between grid points).
std::pair<HostImage, Truth> off_grid(std::mt19937_64& rng, double noise, double smin = 0.8, double smax = 3.6) {
  std::uniform_real_distribution<double> us(smin, smax), ub(0.1, 0.4), upeak(0.2, 0.45), uc(-1.5, 1.5);
  Truth t{ub(rng), 0, us(rng), us(rng), 15 + uc(rng), 15 + uc(rng)};
  t.s = upeak(rng) * 2 * kPi * t.sx * t.sy;
  return {render(PixelType::f32, 31, 31, t.b, t.s, t.sx, t.sy, t.xc, t.yc, noise, &rng), t};
}

TEST(FitReference, OffGridAndNoisyNearTruth) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  const FitParams grid = params(7), refined = params(7, 20);
  for (int trial = 0; trial < 40; ++trial) {
    const auto [img, t] = off_grid(rng, 0.003);
    const Fit g = ref_fit(img, {15, 15}, grid), f = ref_fit(img, {15, 15}, refined);
    SCOPED_TRACE(test::trace("reference", seed,
                             "truth sx " + std::to_string(t.sx) + " sy " + std::to_string(t.sy) + " centre (" +
                                 std::to_string(t.xc) + "," + std::to_string(t.yc) + "); grid " + describe(g) +
                                 "; refined " + describe(f)));
    // The centre is the brightest pixel: the one nearest the true centre (within 0.5 px),
    // or, when the truth lies near a half-pixel boundary, its neighbour if the noise flips
    // the two (seen): within 1 px.
    EXPECT_LE(std::abs(15 + g.u0 - t.xc), 1.0);
    EXPECT_LE(std::abs(15 + g.v0 - t.yc), 1.0);
    // The model centre sits on the brightest pixel, up to 0.5 px (per axis) off the true
    // centre; that misfit and the noise (0.003 rms against peaks of 0.2-0.45, which leaves
    // wide sigmas poorly determined) make the error. Worst over 5000 draws (seed 7,
    // DISABLED_FitMeasure): grid sigma 0.44 px, grid b 0.0093, refined sigma 0.34 px, refined
    // b 0.0065. Bounds: 0.6 px and 0.02 on the grid, 0.5 px and 0.012 refined.
    EXPECT_LE(std::abs(g.descriptor[2] - t.sx), 0.6);
    EXPECT_LE(std::abs(g.descriptor[3] - t.sy), 0.6);
    EXPECT_LE(std::abs(g.descriptor[0] - t.b), 0.02);
    EXPECT_LE(std::abs(f.descriptor[2] - t.sx), 0.5);
    EXPECT_LE(std::abs(f.descriptor[3] - t.sy), 0.5);
    EXPECT_LE(std::abs(f.descriptor[0] - t.b), 0.012);
    EXPECT_LE(f.sse, g.sse);
  }
  // With the centre on a pixel the refined fit recovers sigma to noise level.
  for (int trial = 0; trial < 20; ++trial) {
    std::uniform_real_distribution<double> us(0.8, 3.6);
    const double sx = us(rng), sy = us(rng), b = 0.3, s = 0.3 * 2 * kPi * sx * sy;
    const HostImage img = render(PixelType::f32, 31, 31, b, s, sx, sy, 16, 14, 0.002, &rng);
    const Fit f = ref_fit(img, {15, 15}, refined);
    SCOPED_TRACE(
        test::trace("reference", seed,
                    "on-pixel truth sx " + std::to_string(sx) + " sy " + std::to_string(sy) + "; " + describe(f)));
    // Only the noise (0.002 rms against a 0.3 peak) is left: worst over 3000 draws 2.2%
    // relative on sigma and s, 1.0e-3 on b. Bounds 5% and 0.003 (the truth is no grid cell,
    // so this also shows the refinement leaves the grid: the grid alone is off by <= 0.125 px).
    EXPECT_LE(std::abs(f.descriptor[2] - sx), 0.05 * sx);
    EXPECT_LE(std::abs(f.descriptor[3] - sy), 0.05 * sy);
    EXPECT_LE(std::abs(f.descriptor[1] - s), 0.05 * s);
    EXPECT_LE(std::abs(f.descriptor[0] - b), 0.003);
  }
}

// ---------------------------------------------------------------- (c) refinement

// The same model for Eigen's unsupported LevenbergMarquardt (MINPACK lmder).
struct EigenModel {
  using Scalar = double;
  using InputType = Eigen::VectorXd;
  using ValueType = Eigen::VectorXd;
  using JacobianType = Eigen::MatrixXd;
  enum { InputsAtCompileTime = Eigen::Dynamic, ValuesAtCompileTime = Eigen::Dynamic };
  const Window* w;
  int u0, v0;
  int inputs() const { return 4; }
  int values() const { return w->count(); }
  // x = (sx, sy, b, s)
  int operator()(const Eigen::VectorXd& x, Eigen::VectorXd& f) const {
    int i = 0;
    for (int v = -w->r; v <= w->r; ++v)
      for (int u = -w->r; u <= w->r; ++u, ++i) f[i] = x[2] + x[3] * tmpl(u - u0, v - v0, x[0], x[1]) - w->at(u, v);
    return 0;
  }
  int df(const Eigen::VectorXd& x, Eigen::MatrixXd& j) const {
    int i = 0;
    for (int v = -w->r; v <= w->r; ++v)
      for (int u = -w->r; u <= w->r; ++u, ++i) {
        const double dx = u - u0, dy = v - v0, t = tmpl(dx, dy, x[0], x[1]);
        j(i, 0) = x[3] * t * (dx * dx / (x[0] * x[0] * x[0]) - 1 / x[0]);
        j(i, 1) = x[3] * t * (dy * dy / (x[1] * x[1] * x[1]) - 1 / x[1]);
        j(i, 2) = 1;
        j(i, 3) = t;
      }
    return 0;
  }
};

TEST(FitReference, RefinementMatchesEigenLevenbergMarquardt) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (int trial = 0; trial < 30; ++trial) {
    const auto [img, t] = off_grid(rng, 0.003, 1.0, 3.0);
    const Fit g = ref_fit(img, {15, 15}, params(7)), f = ref_fit(img, {15, 15}, params(7, 20));
    const Window w = window(img, {15, 15}, 7);
    EigenModel model{&w, g.u0, g.v0};
    Eigen::VectorXd x(4);
    x << g.descriptor[2], g.descriptor[3], g.descriptor[0], g.descriptor[1];
    Eigen::LevenbergMarquardt<EigenModel> lm(model);
    lm.parameters.ftol = lm.parameters.xtol = 1e-14;
    lm.minimize(x);
    Model e{x[2], x[3], x[0], x[1]};
    const double esse = sse_of(w, g.u0, g.v0, e);
    SCOPED_TRACE(test::trace("reference", seed,
                             "eigen sx " + std::to_string(x[0]) + " sy " + std::to_string(x[1]) + " b " +
                                 std::to_string(x[2]) + " s " + std::to_string(x[3]) + " sse " + std::to_string(esse) +
                                 "; ours " + describe(f)));
    // Both converge to the same minimum (Gauss-Newton is quadratic near it, 20 steps are
    // plenty from the grid cell): SSE to 1e-9 relative, and since the SSE is quadratic at
    // the minimum a 1e-9 SSE gap allows parameter gaps of ~sqrt(1e-9); 1e-5 relative holds.
    EXPECT_NEAR(f.sse, esse, 1e-9 * esse);
    EXPECT_NEAR(f.descriptor[2], x[0], 1e-5 * x[0]);
    EXPECT_NEAR(f.descriptor[3], x[1], 1e-5 * x[1]);
    EXPECT_NEAR(f.descriptor[0], x[2], 1e-5 * std::abs(x[2]));
    EXPECT_NEAR(f.descriptor[1], x[3], 1e-5 * std::abs(x[3]));
    EXPECT_LE(f.sse, g.sse);
    // The reported SSE is the residual sum of the reported parameters.
    EXPECT_NEAR(f.sse, sse_of(w, f.u0, f.v0, model_of(f)), 1e-12 * (1 + f.sse));
  }
}

// SPEC's LM loop written again on Eigen's dynamic types and the functor above (its own
// Jacobian and residuals): Marquardt damping diag(J^T J) (zero entries raised to 1e-12 of
// the largest), lambda0 = 1e-3, x10 on reject, /10 on accept, every trial counts as a step,
// sigma clamped before the trial's SSE; see fit.cpp.
// `margin`, if given, receives the smallest relative gap |SSE_trial - SSE| / SSE of any
// accept/reject decision: below float64 rounding, the two implementations may branch apart.
Eigen::VectorXd spec_lm(const EigenModel& model, Eigen::VectorXd x, int steps, double lo, double hi,
                        double* margin = nullptr) {
  if (margin) *margin = INFINITY;
  Eigen::VectorXd f(model.values());
  Eigen::MatrixXd j(model.values(), 4);
  model(x, f);
  double sse = f.squaredNorm(), lambda = 1e-3;
  for (int i = 0; i < steps; ++i) {
    model.df(x, j);
    const Eigen::MatrixXd jtj = j.transpose() * j;
    Eigen::VectorXd d = jtj.diagonal();
    d = d.cwiseMax(1e-12 * d.maxCoeff());
    const Eigen::VectorXd step = (jtj + lambda * Eigen::MatrixXd(d.asDiagonal())).fullPivLu().solve(-j.transpose() * f);
    Eigen::VectorXd trial = x + step;
    trial[0] = std::clamp(trial[0], lo, hi);
    trial[1] = std::clamp(trial[1], lo, hi);
    Eigen::VectorXd ft(model.values());
    model(trial, ft);
    if (margin) *margin = std::min(*margin, std::abs(ft.squaredNorm() - sse) / std::max(sse, 1e-300));
    if (ft.squaredNorm() < sse) {
      x = trial, f = ft, sse = ft.squaredNorm(), lambda = std::max(lambda / 10, 1e-20);
    } else {
      lambda = std::min(lambda * 10, 1e20);
    }
  }
  return x;
}

TEST(FitReference, RefinementStepsFollowSpec) {
  // Step by step (m = 1, 2, 3, 6, 12), not only the converged point: checks the analytic
  // Jacobian, the damping form, lambda0 and its schedule. Both are float64 and do the same
  // arithmetic in a different order; J^T J of a wide Gaussian is ill-conditioned (s and sigma
  // trade off, condition ~1e8), so 1e-16 rounding becomes ~1e-8 in a step (seen: 5e-9):
  // 1e-7 relative. A wrong Jacobian term or lambda schedule moves a step by >> 1e-5.
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (int trial = 0; trial < 12; ++trial) {
    // Half are pure noise windows, where many trials are rejected (the x10 branch).
    const HostImage img = trial % 2 ? off_grid(rng, 0.003).first : test::random_image(PixelType::f32, 31, 31, rng);
    const Fit g = ref_fit(img, {15, 15}, params(7));
    const Window w = window(img, {15, 15}, 7);
    const EigenModel model{&w, g.u0, g.v0};
    Eigen::VectorXd x0(4);
    x0 << g.descriptor[2], g.descriptor[3], g.descriptor[0], g.descriptor[1];
    for (int m : {1, 2, 3, 6, 12}) {
      const Fit f = ref_fit(img, {15, 15}, params(7, m));
      double margin = 0;
      const Eigen::VectorXd x = spec_lm(model, x0, m, 0.25, 8.0, &margin);
      SCOPED_TRACE(test::trace("reference", seed, "m " + std::to_string(m) + " " + describe(f)));
      // A decision whose SSEs differ by less than float64 can resolve may go either way in the
      // two arithmetic orders (seen on pure-noise windows: trajectories 3e-7 apart). Then the
      // paths are both valid: require only the same SSE to 1e-9.
      if (margin < 1e-12) {
        Eigen::VectorXd fx(model.values());
        model(x, fx);
        EXPECT_NEAR(f.sse, fx.squaredNorm(), 1e-9 * f.sse);
        continue;
      }
      const double rel = 1e-7;
      EXPECT_NEAR(f.descriptor[2], x[0], rel * x[0]);
      EXPECT_NEAR(f.descriptor[3], x[1], rel * x[1]);
      EXPECT_NEAR(f.descriptor[0], x[2], rel * std::abs(x[2]));
      EXPECT_NEAR(f.descriptor[1], x[3], rel * std::abs(x[3]));
    }
  }
}

TEST(FitReference, RefinementNeverIncreasesSse) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  SCOPED_TRACE(test::trace("reference", seed));
  // Arbitrary windows (noise, spots, clipped corners): the m-step run is a prefix of the
  // (m+1)-step run and a trial is kept only if it lowers the SSE, so SSE(m) is non-increasing.
  const HostImage noise = test::random_image(PixelType::u8, 40, 30, rng);
  const HostImage spots = test::spotty_image(PixelType::f32, 97, 83, rng);
  std::uniform_int_distribution<int> ux(0, 39), uy(0, 29), sx(0, 96), sy(0, 82);
  std::vector<std::pair<const HostImage*, Point>> cases = {{&noise, {0, 0}}, {&spots, {96, 82}}};
  for (int i = 0; i < 6; ++i)
    cases.push_back({&noise, {ux(rng), uy(rng)}}), cases.push_back({&spots, {sx(rng), sy(rng)}});
  for (auto [img, at] : cases) {
    double last = INFINITY;
    for (int m : {0, 1, 2, 3, 5, 8, 13}) {
      const Fit f = ref_fit(*img, at, params(4, m, 8));
      EXPECT_LE(f.sse, last) << "m " << m << " at " << at.x << "," << at.y;
      const double lo = 0.25, hi = 2 * (0.5 + 7 * 0.25);
      EXPECT_GE(f.descriptor[2], lo);
      EXPECT_LE(f.descriptor[2], hi);
      EXPECT_GE(f.descriptor[3], lo);
      EXPECT_LE(f.descriptor[3], hi);
      last = f.sse;
    }
  }
}

TEST(FitReference, RefinementClampsSigma) {
  // A sigma-3 Gaussian fitted on a one-value grid {0.5}: sigma is held at 2 * 0.5 = 1.
  const HostImage img = render(PixelType::f32, 21, 21, 0.2, 0.4 * 2 * kPi * 9, 3, 3, 10, 10);
  const Fit f = ref_fit(img, {10, 10}, params(5, 30, 1));
  EXPECT_DOUBLE_EQ(f.descriptor[2], 1.0);
  EXPECT_DOUBLE_EQ(f.descriptor[3], 1.0);
  EXPECT_LT(f.sse, ref_fit(img, {10, 10}, params(5, 0, 1)).sse);
}

// ---------------------------------------------------------------- (d) descriptor

TEST(FitReference, DescriptorFlatWindowByHand) {
  // Flat u8 window of 128: every cell fits with s = 0, b = 128/255, SSE = 0, so all ties
  // resolve to cell (0, 0) and the centre to the first pixel (-r, -r); every half-sign sum
  // is 0, so s_Y = log(eps / b); SBR = 1.
  HostImage img(PixelType::u8, 5, 4);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 5; ++x) img.at<std::uint8_t>(x, y) = 128;
  for (int r : {1, 2}) {
    const Fit f = ref_fit(img, {1, 2}, params(r, 3));
    const double b = 128.0 / 255;
    EXPECT_EQ(f.u0, -r);
    EXPECT_EQ(f.v0, -r);
    EXPECT_EQ(f.sigma_x_index, 0);
    EXPECT_EQ(f.sigma_y_index, 0);
    EXPECT_NEAR(f.descriptor[0], b, 1e-15);
    EXPECT_EQ(f.descriptor[1], 0.0);
    EXPECT_NEAR(f.descriptor[4], 1.0, 1e-15);
    for (int i = 5; i < kDescriptorSize; ++i) EXPECT_NEAR(f.descriptor[i], std::log(1e-6 / b), 1e-12) << i;
    EXPECT_NEAR(f.sse, 0.0, 1e-28);
  }
}

TEST(FitReference, DescriptorExactModelByHand) {
  // An f32 window that is exactly b + s T with peak s/(2 pi sx sy) = 0.5 over b = 0.25 on the
  // grid cell (1.0, 1.5): SBR = (0.25 + 0.5) / 0.25 = 3; the residual is float32 rounding
  // (< 2^-24 per pixel, sums < 9 * 6e-8 < eps), so every s_Y = log(eps / 0.25).
  const double sx = 1.0, sy = 1.5, s = 0.5 * 2 * kPi * sx * sy;
  const HostImage img = render(PixelType::f32, 9, 9, 0.25, s, sx, sy, 4, 4);
  FitParams p = params(1, 0, 3);  // r = 1 (3 x 3 window), three sigmas
  p.sigma_step = 0.5;             // grid 0.5, 1.0, 1.5
  const Fit f = ref_fit(img, {4, 4}, p);
  EXPECT_EQ(f.sigma_x_index, 1);
  EXPECT_EQ(f.sigma_y_index, 2);
  EXPECT_NEAR(f.descriptor[4], 3.0, 1e-5);
  for (int i = 5; i < kDescriptorSize; ++i) EXPECT_NEAR(f.descriptor[i], std::log(1e-6 / 0.25), 1e-5) << i;
}

TEST(FitReference, DescriptorMatchesBruteForce) {
  // Every value against the straightforward computation above (2-D templates, uncentred
  // normal equations, the SPEC formulas) on small windows where regions overlap C (r = 2, 3)
  // or C is the centre pixel alone (r = 1), with clipped borders.
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  SCOPED_TRACE(test::trace("reference", seed));
  const HostImage spots = test::spotty_image(PixelType::u16, 61, 37, rng);
  const HostImage noise = test::random_image(PixelType::f32, 13, 11, rng);
  std::uniform_int_distribution<int> ux(0, 60), uy(0, 36), nx(0, 12), ny(0, 10);
  int compared = 0;
  for (int i = 0; i < 30; ++i) {
    const HostImage& img = i % 2 ? spots : noise;
    const Point at = i % 2 ? Point{ux(rng), uy(rng)} : Point{nx(rng), ny(rng)};
    const FitParams p = params(1 + i % 3, 0, 6);
    const Fit f = ref_fit(img, at, p);
    const Window w = window(img, at, p.r);
    const Brute bf = brute_fit(w, p);
    SCOPED_TRACE(describe(f));
    EXPECT_EQ(f.u0, bf.u0);
    EXPECT_EQ(f.v0, bf.v0);
    EXPECT_NEAR(f.sse, bf.sse, 1e-12);
    // Two cells within rounding of each other may legitimately swap: skip those.
    if (bf.second <= bf.sse * (1 + 1e-9) + 1e-15) continue;
    ++compared;
    EXPECT_EQ(f.sigma_x_index, bf.kx);
    EXPECT_EQ(f.sigma_y_index, bf.ky);
    const auto d = descriptor_of(w, bf.u0, bf.v0, bf.m);
    for (int k = 0; k < kDescriptorSize; ++k) EXPECT_NEAR(f.descriptor[k], d[k], 1e-9 * (1 + std::abs(d[k]))) << k;
  }
  EXPECT_GE(compared, 20);
}

// ---------------------------------------------------------------- (e) every backend

// SPEC's comparison of a backend fit with the reference's for the same window (see the
// tolerance notes inline). `p` is the plan's parameters.
void compare(const Fit& got, const Fit& ref, const HostImage& img, const FitParams& p) {
  SCOPED_TRACE("backend " + describe(got) + "\nreference " + describe(ref));
  ASSERT_EQ(got.x, ref.x);
  ASSERT_EQ(got.y, ref.y);
  for (double d : got.descriptor) ASSERT_TRUE(std::isfinite(d));
  const Window w = window(img, {ref.x, ref.y}, p.r);
  const int n = w.count();
  // A float32 residual of values <= 1 carries a few ulp of error (say 8 * 2^-24), so an
  // SSE near zero is known only to n * (8 * 2^-24)^2 (5e-11 for r = 7): the absolute floor.
  const double floor = n * (8 * kF32) * (8 * kF32);
  // The SSE the backend's own parameters achieve, in float64 (its reported SSE must be it).
  ASSERT_GE(got.u0, -p.r);
  ASSERT_LE(got.u0, p.r);
  ASSERT_GE(got.v0, -p.r);
  ASSERT_LE(got.v0, p.r);
  const double achieved = sse_of(w, got.u0, got.v0, model_of(got));
  EXPECT_NEAR(got.sse, achieved, 1e-4 * achieved + floor);
  // The centre is argmax |V - mu|; a float32 backend's mean rounds at ~1e-7, so where another
  // pixel is within 1e-6 of the top it may take that one (as SPEC lets it take a grid cell
  // within rounding). Its fit then belongs to another centre: only its own SSE is checked.
  const double mu0 = mean(w);
  const bool centre_near_tie = (got.u0 != ref.u0 || got.v0 != ref.v0) &&
                               std::abs(w.at(got.u0, got.v0) - mu0) > std::abs(w.at(ref.u0, ref.v0) - mu0) - 1e-6;
  if (centre_near_tie) return;
  // The grid compares SSE = sum Vc^2 - gain (SPEC's normal equations); in float32 that
  // quantity rounds at a few ulp of sum Vc^2, not of the SSE, so for a good fit (SSE << sum
  // Vc^2) two cells closer than 8 * 2^-24 * sum Vc^2 are "within rounding of each other" and
  // a backend may pick either (SPEC): that much is added to SPEC's relative 1e-4.
  double energy = 0;
  for (double x : w.v) energy += (x - mu0) * (x - mu0);
  EXPECT_LE(achieved, ref.sse * (1 + 1e-4) + floor + 8 * kF32 * energy);
  if (p.refine > 0) return;  // LM trajectories in float32 may differ; the SSE is the contract
  // Parameters only where the reference's choice is clear: the centre's |V - mu| beats every
  // other value by > 1e-6 (float32 mean and window round at ~1e-7), and the second-best cell's
  // SSE exceeds the best's by a relative 1e-3 (far beyond float32 rounding of the SSE, ~1e-5).
  const double mu = mean(w), top = std::abs(w.at(ref.u0, ref.v0) - mu);
  for (int v = -p.r; v <= p.r; ++v)
    for (int u = -p.r; u <= p.r; ++u)
      if (w.at(u, v) != w.at(ref.u0, ref.v0) && std::abs(w.at(u, v) - mu) > top - 1e-6) return;
  const Brute bf = brute_fit(w, p);
  if (!(bf.second > bf.sse * (1 + 1e-3) + floor + 8 * kF32 * energy)) return;
  EXPECT_EQ(got.u0, ref.u0);
  EXPECT_EQ(got.v0, ref.v0);
  EXPECT_EQ(got.sigma_x_index, ref.sigma_x_index);
  EXPECT_EQ(got.sigma_y_index, ref.sigma_y_index);
  // Float32 sums of n <= 225 terms carry <= n * 2^-24 ~ 1.3e-5 relative error and the 2x2
  // solve amplifies it by its condition: 1e-4 of the window's scale for b and for the peak
  // height s / (2 pi sx sy) where that condition is <= 10, proportionally more above it;
  // sigma is a grid value (float32: 1e-6). The condition that counts for relative errors in
  // the sums is that of the equilibrated normal matrix, (1 + |rho|) / (1 - |rho|) with rho the
  // correlation of the columns 1 and G: a wide template on a small window (r = 1, sigma 4) is
  // nearly constant there, rho -> 1, and b and s trade off against each other (seen: 1.7e-4
  // of the scale on a 3x3 window, u16, seed 13440281100436647373, four backends).
  double scale = 0;
  for (double x : w.v) scale = std::max(scale, std::abs(x));
  scale = std::max(scale, 1e-3);
  double s1 = 0, sg = 0, sgg = 0;
  for (int v = -p.r; v <= p.r; ++v)
    for (int u = -p.r; u <= p.r; ++u) {
      const double gk = tmpl(u - ref.u0, v - ref.v0, ref.descriptor[2], ref.descriptor[3]);
      s1 += 1, sg += gk, sgg += gk * gk;
    }
  const double rho = std::min(std::abs(sg) / std::sqrt(s1 * sgg), 1 - 1e-12);
  // What the tolerances below scale with: the window's scale times the condition over 10.
  const double err = scale * std::max(1.0, (1 + rho) / (1 - rho) / 10);
  const auto& g = got.descriptor;
  const auto& e = ref.descriptor;
  EXPECT_NEAR(g[2], e[2], 1e-6 * e[2]);
  EXPECT_NEAR(g[3], e[3], 1e-6 * e[3]);
  EXPECT_NEAR(g[0], e[0], 1e-4 * err);
  EXPECT_NEAR(g[1] / (2 * kPi * g[2] * g[3]), e[1] / (2 * kPi * e[2] * e[3]), 1e-4 * err);
  const double bd = std::max(std::abs(e[0]), kEps);
  EXPECT_NEAR(g[4], e[4], 1e-4 * err / bd * (1 + e[4]));
  // s_Y = log(max(S, eps) / max(|b|, eps)): each residual moves by <= 2e-4 * err (b and the
  // peak), a region sum (a quadrant has r^2 pixels, C (2 floor(r/2) + 1)^2; `region` is the
  // larger) by <= region * 2e-4 * err, so log moves by that over max(S, eps), plus
  // 1e-4 * err / |b| from the denominator. A sum at rounding level is honestly noise.
  const Window dummy = w;
  const int h = p.r / 2;
  const int region = std::max(p.r * p.r, (2 * h + 1) * (2 * h + 1));
  double sp[5] = {}, sn[5] = {};
  for (int v = -p.r; v <= p.r; ++v)
    for (int u = -p.r; u <= p.r; ++u) {
      const double d = e[0] + e[1] * tmpl(u - ref.u0, v - ref.v0, e[2], e[3]) - dummy.at(u, v);
      const bool in[5] = {u < 0 && v<0, u> 0 && v<0, u<0 && v> 0, u> 0 && v > 0, std::abs(u) <= h && std::abs(v) <= h};
      for (int k = 0; k < 5; ++k)
        if (in[k]) (d > 0 ? sp[k] : sn[k]) += std::abs(d);
    }
  const double smin_p = *std::min_element(sp, sp + 5), smax_p = *std::max_element(sp, sp + 5);
  const double smin_n = *std::min_element(sn, sn + 5), smax_n = *std::max_element(sn, sn + 5);
  const double sums[14] = {smin_p, smax_p, smin_n, smax_n, sp[0], sp[1], sp[2],
                           sp[3],  sp[4],  sn[0],  sn[1],  sn[2], sn[3], sn[4]};
  for (int k = 0; k < 14; ++k) {
    const double tol = region * 2e-4 * err / std::max(sums[k], kEps) + 1e-4 * err / bd + 1e-9;
    EXPECT_NEAR(g[5 + k], e[5 + k], tol) << "descriptor[" << 5 + k << "]";
  }
}

// The comparison itself must be able to fail: a worse SSE, a misreported SSE, another cell.
struct CompareCase {
  HostImage img;
  Fit ref;
  FitParams p;
};
CompareCase& compare_case() {
  static CompareCase c = [] {
    const double sx = 1.5, sy = 2.0;
    std::mt19937_64 rng(3);  // fixed: this checks the checker, not the kernel
    CompareCase k{
        render(PixelType::f32, 21, 21, 0.3, 0.3 * 2 * kPi * sx * sy, sx, sy, 11, 9, 0.01, &rng), {}, params(5)};
    k.ref = ref_fit(k.img, {10, 10}, k.p);
    return k;
  }();
  return c;
}
void compare_modified(void (*change)(Fit&)) {
  Fit f = compare_case().ref;
  change(f);
  compare(f, compare_case().ref, compare_case().img, compare_case().p);
}

int failures_of(void (*change)(Fit&)) {
  ::testing::TestPartResultArray results;
  {
    const ::testing::ScopedFakeTestPartResultReporter reporter(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &results);
    compare_modified(change);
  }
  return results.size();
}

TEST(FitCompare, CatchesWrongFits) {
  EXPECT_EQ(failures_of([](Fit&) {}), 0);                                         // the reference against itself passes
  EXPECT_GE(failures_of([](Fit& f) { f.descriptor[0] += 1e-3, f.sse = 0; }), 1);  // worse, misreported
  EXPECT_GE(failures_of([](Fit& f) { f.sse *= 0.999; }), 1);                      // misreported
  EXPECT_GE(failures_of([](Fit& f) { f.sigma_x_index += 1; }), 1);                // another cell
  EXPECT_GE(failures_of([](Fit& f) { f.descriptor[9] += 0.5; }), 1);              // s+_UL off
  EXPECT_GE(failures_of([](Fit& f) { f.descriptor[1] *= 1.001; }), 1);            // s off by 1e-3
}

class FitBackend : public ::testing::TestWithParam<std::string> {};

// Points in a frame: the corners (windows clipped on two sides), then random ones.
std::vector<Point> points_in(int w, int h, int count, std::mt19937_64& rng) {
  std::vector<Point> pts = {{0, 0}, {w - 1, h - 1}, {w - 1, 0}, {0, h - 1}};
  std::uniform_int_distribution<int> ux(0, w - 1), uy(0, h - 1);
  while (static_cast<int>(pts.size()) < count) pts.push_back({ux(rng), uy(rng)});
  pts.resize(count);
  return pts;
}

TEST_P(FitBackend, MatchesReferenceOnOddSizes) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  int i = 0;
  for (PixelType t : test::kAllTypes)
    for (auto [wd, ht] : test::odd_sizes()) {
      const FitParams p = params(std::array{1, 2, 7, 4}[i % 4], i % 3 == 2 ? 10 : 0);
      ++i;
      SCOPED_TRACE(test::trace(GetParam(), seed,
                               std::string(to_string(t)) + " " + std::to_string(wd) + "x" + std::to_string(ht) +
                                   " r=" + std::to_string(p.r) + " refine=" + std::to_string(p.refine)));
      const HostImage in = test::spotty_image(t, wd, ht, rng);
      // 1..11 points a call: batches smaller and larger than any backend's task or vector size.
      const std::vector<Point> pts = points_in(wd, ht, 1 + (i * 5) % 11, rng);
      const std::vector<Fit> got = ctx.fit(ctx.upload(in), pts, ctx.make_fit_plan(p));
      ASSERT_EQ(got.size(), pts.size());
      for (std::size_t k = 0; k < pts.size(); ++k) compare(got[k], ref_fit(in, pts[k], p), in, p);
    }
}

TEST_P(FitBackend, SixteenMegapixelFrame) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace(GetParam(), seed, "u8 4096x4096 r=7"));
  std::mt19937_64 rng(seed);
  const HostImage in = test::spotty_image(PixelType::u8, 4096, 4096, rng);
  // Spot pixels (|I - 128| > 40 levels: spots are 25..90 levels high, the noise 2.5 rms),
  // at most one per 8 x 8 block, topped up with random points to 300; fitted through the
  // Candidate overload.
  std::vector<Candidate> cands;
  std::vector<char> taken((4096 / 8) * (4096 / 8), 0);
  for (int y = 0; y < 4096 && cands.size() < 200; ++y)
    for (int x = 0; x < 4096 && cands.size() < 200; ++x)
      if (std::abs(int(in.at<std::uint8_t>(x, y)) - 128) > 40 && !taken[(y / 8) * 512 + x / 8]) {
        taken[(y / 8) * 512 + x / 8] = 1;
        cands.push_back({x, y, 0.0, Polarity::bright});
      }
  for (const Point& q : points_in(4096, 4096, 300 - static_cast<int>(cands.size()), rng))
    cands.push_back({q.x, q.y, 0.0, Polarity::bright});
  const FitParams p = params(7);
  const std::vector<Fit> got = ctx.fit(ctx.upload(in), cands, ctx.make_fit_plan(p));
  ASSERT_EQ(got.size(), cands.size());
  for (std::size_t k = 0; k < cands.size(); ++k) compare(got[k], ref_fit(in, {cands[k].x, cands[k].y}, p), in, p);
}

INSTANTIATE_TEST_SUITE_P(Backends, FitBackend, ::testing::ValuesIn(test::all_backends()), test::backend_test_name);

// ---------------------------------------------------------------- (f) API errors

TEST(FitApi, CandidateOverloadAndPlanErrors) {
  Context ctx = Context::open("reference");
  Context other = Context::open("reference");
  HostImage h(PixelType::f32, 16, 9);
  const Image img = ctx.upload(h);
  const FitPlan plan = ctx.make_fit_plan({});
  auto expect_error = [](auto&& f, const std::string& needle) {
    try {
      f();
      ADD_FAILURE() << "no daa::Error (expected one mentioning '" << needle << "')";
    } catch (const Error& e) {
      EXPECT_EQ(e.category(), ErrorCategory::invalid_argument) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const std::vector<Candidate> bad = {{2, 2, 1.0, Polarity::bright}, {3, 9, 1.0, Polarity::dark}};
  expect_error([&] { ctx.fit(img, bad, plan); }, "at[1] = (3, 9) is outside the frame [0, 15] x [0, 8]");
  const std::vector<Point> neg = {{-1, 0}};
  expect_error([&] { ctx.fit(img, neg, plan); }, "at[0] = (-1, 0)");
  const std::vector<Point> ok = {{0, 0}};
  expect_error([&] { ctx.fit(img, ok, FitPlan{}); }, "plan is empty");
  expect_error([&] { ctx.fit(img, ok, other.make_fit_plan({})); }, "plan belongs to another context");
  expect_error([&] { other.fit(img, ok, FitParams{}); }, "frame belongs to another context");
  FitParams fp;
  fp.refine = 1001;
  expect_error([&] { ctx.make_fit_plan(fp); }, "refine = 1001");
  fp = {};
  fp.sigma_min = -1;
  expect_error([&] { ctx.make_fit_plan(fp); }, "sigma_min");
  fp = {};
  fp.sigma_count = 65;
  expect_error([&] { ctx.make_fit_plan(fp); }, "sigma_count = 65");
  // Valid calls: an empty list gives no fits; the Candidate overload equals the Point one.
  EXPECT_TRUE(ctx.fit(img, std::vector<Point>{}, plan).empty());
  const std::vector<Candidate> good = {{2, 2, 1.0, Polarity::bright}, {15, 8, 1.0, Polarity::dark}};
  const std::vector<Point> good_pts = {{2, 2}, {15, 8}};
  const auto a = ctx.fit(img, good, plan), b = ctx.fit(img, good_pts, plan);
  ASSERT_EQ(a.size(), 2u);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(a[k].x, good_pts[k].x);
    EXPECT_EQ(a[k].y, good_pts[k].y);
    EXPECT_EQ(a[k].descriptor, b[k].descriptor);
  }
}

// Not a check: `--gtest_also_run_disabled_tests --gtest_filter='*FitThroughput*'` prints the
// reference's fits/s for r = 7 (default grid, m = 0 and m = 5).
TEST(DISABLED_FitThroughput, ReferenceR7) {
  std::mt19937_64 rng(1);
  const HostImage in = test::spotty_image(PixelType::u8, 1024, 1024, rng);
  const std::vector<Point> pts = points_in(1024, 1024, 2000, rng);
  for (int m : {0, 5}) {
    const auto t = detail::make_fit_templates(params(7, m));
    const auto t0 = std::chrono::steady_clock::now();
    double sink = 0;
    for (const Point& q : pts) sink += reference::fit(in.view(), q, *t).sse;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("reference K3 r=7 m=%d: %.0f fits/s (%.3f s for %zu, sink %g)\n", m, pts.size() / s, s, pts.size(),
                sink);
  }
}

}  // namespace
}  // namespace daa
namespace daa {
namespace {
// Not a check: the measurement behind the figures in OffGridAndNoisyNearTruth
// (`--gtest_also_run_disabled_tests --gtest_filter='*FitMeasure*'`).
TEST(DISABLED_FitMeasure, OffGridWorstErrors) {
  std::mt19937_64 rng(7);
  double e[8] = {};
  for (int trial = 0; trial < 5000; ++trial) {
    const auto [img, t] = off_grid(rng, 0.003);
    const Fit g = ref_fit(img, {15, 15}, params(7)), f = ref_fit(img, {15, 15}, params(7, 20));
    e[0] = std::max(e[0], std::abs(g.descriptor[2] - t.sx));
    e[0] = std::max(e[0], std::abs(g.descriptor[3] - t.sy));
    e[1] = std::max(e[1], std::abs(g.descriptor[0] - t.b));
    e[2] = std::max(e[2], std::abs(f.descriptor[2] - t.sx));
    e[2] = std::max(e[2], std::abs(f.descriptor[3] - t.sy));
    e[3] = std::max(e[3], std::abs(f.descriptor[0] - t.b));
    e[4] = std::max(e[4], std::abs(f.descriptor[1] - t.s) / t.s);
    e[5] = std::max(e[5], std::abs(g.descriptor[1] - t.s) / t.s);
  }
  for (int trial = 0; trial < 3000; ++trial) {
    std::uniform_real_distribution<double> us(0.8, 3.6);
    const double sx = us(rng), sy = us(rng), b = 0.3, s = 0.3 * 2 * kPi * sx * sy;
    const HostImage img = render(PixelType::f32, 31, 31, b, s, sx, sy, 16, 14, 0.002, &rng);
    const Fit f = ref_fit(img, {15, 15}, params(7, 20));
    e[6] = std::max({e[6], std::abs(f.descriptor[2] - sx) / sx, std::abs(f.descriptor[3] - sy) / sy,
                     std::abs(f.descriptor[1] - s) / s});
    e[7] = std::max(e[7], std::abs(f.descriptor[0] - b));
  }
  for (double x : e) std::printf("%g ", x);
  std::printf("\n");
}
}  // namespace
}  // namespace daa
