// K4 Horn-Schunck: the reference against independent facts (a known shift, the variants'
// common fixed point, the energy of eq. 9, Middlebury ground truth), then every backend
// against the reference, and the .flo files.
//
// The reference computes in float64 (it is the truth float32 backends are measured
// against); the checks of the reference itself below are therefore tight, and the
// float32 backends get the tolerance derived at kRelL2Tol / kMaxAbsTol.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "backends/reference/reference.h"
#include "harness.h"
#include "host/src/access.h"

namespace daa {
namespace {

// ------------------------------------------------------------------ helpers

struct Flow {
  HostImage u, v;
};

Flow zero_flow(int w, int h) { return {HostImage(PixelType::f32, w, h), HostImage(PixelType::f32, w, h)}; }

Flow reference_flow(const HostImage& i1, const HostImage& i2, const FlowParams& p, const Flow* init = nullptr) {
  Flow f = init ? Flow{init->u, init->v} : zero_flow(i1.width(), i1.height());
  reference::horn_schunck(i1.view(), i2.view(), f.u.view(), f.v.view(), p);
  return f;
}

FlowParams params(FlowVariant variant, int iterations, double alpha = 0.02, double omega = 1.9) {
  FlowParams p;
  p.variant = variant;
  p.iterations = iterations;
  p.alpha = alpha;
  p.omega = omega;
  return p;
}

std::string name_of(const HostImage& img, const std::string& extra = "") {
  return std::string(to_string(img.type())) + " " + std::to_string(img.width()) + "x" + std::to_string(img.height()) +
         (extra.empty() ? "" : " " + extra);
}

/// f(I) of the SPEC, read independently of the reference's own helpers.
double f_of(const HostImage& img, int x, int y) {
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
  return 0.0;
}

/// An f32 image from a function of (x, y).
template <class F>
HostImage f32_image(int w, int h, F&& f) {
  HostImage img(PixelType::f32, w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.at<float>(x, y) = static_cast<float>(f(x, y));
  return img;
}

/// Ix, Iy, It of every pixel, written out term by term from SPEC (not shared with the reference).
struct Grad {
  int w = 0, h = 0;
  std::vector<double> ix, iy, it;
};

Grad gradients(const HostImage& i1, const HostImage& i2) {
  Grad g{i1.width(), i1.height(), {}, {}, {}};
  for (int y = 0; y < g.h; ++y)
    for (int x = 0; x < g.w; ++x) {
      const double a1 = f_of(i1, x, y), b1 = f_of(i1, x + 1, y), c1 = f_of(i1, x, y + 1), d1 = f_of(i1, x + 1, y + 1);
      const double a2 = f_of(i2, x, y), b2 = f_of(i2, x + 1, y), c2 = f_of(i2, x, y + 1), d2 = f_of(i2, x + 1, y + 1);
      g.ix.push_back(0.25 * ((b1 + d1 + b2 + d2) - (a1 + c1 + a2 + c2)));
      g.iy.push_back(0.25 * ((c1 + d1 + c2 + d2) - (a1 + b1 + a2 + b2)));
      g.it.push_back(0.25 * ((a2 + b2 + c2 + d2) - (a1 + b1 + c1 + d1)));
    }
  return g;
}

/// The discrete energy of eq. 9 that the Horn-Schunck update descends:
///   E = sum_p (Ix u + Iy v + It)^2 + alpha^2/2 sum_p sum_d w_d |w_p - w_clamp(p+d)|^2
/// over the eight offsets d (w_d = 1/6 edge, 1/12 corner). The replicate clamp makes the
/// pair weights symmetric, so this is alpha^2 * sum over unordered neighbour pairs.
/// Minimising it in (u_p, v_p) with the neighbours fixed, plus the proximal term
/// alpha^2 a_pp |w_p - w_p_old|^2 where the clamp folds a neighbour onto p itself, is exactly
/// eq. 11: every Gauss-Seidel pixel update can only lower E.
double energy(const Grad& g, const Flow& f, double alpha) {
  double data = 0.0, smooth = 0.0;
  for (int y = 0; y < g.h; ++y)
    for (int x = 0; x < g.w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * g.w + x;
      const double u = f.u.at<float>(x, y), v = f.v.at<float>(x, y);
      const double r = g.ix[i] * u + g.iy[i] * v + g.it[i];
      data += r * r;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0) continue;
          const double wd = (dx == 0 || dy == 0) ? 1.0 / 6.0 : 1.0 / 12.0;
          const int qx = std::clamp(x + dx, 0, g.w - 1), qy = std::clamp(y + dy, 0, g.h - 1);
          const double du = u - f.u.at<float>(qx, qy), dv = v - f.v.at<float>(qx, qy);
          smooth += wd * (du * du + dv * dv);
        }
    }
  return data + alpha * alpha * 0.5 * smooth;
}

/// A plain, independent reading of SPEC K4 in scalar type T (double: a cross-check of the
/// reference; float: what an honest float32 backend computes, to check the tolerance).
template <class T>
Flow plain_horn_schunck(const HostImage& i1, const HostImage& i2, const FlowParams& p) {
  const int w = i1.width(), h = i1.height();
  std::vector<T> e1, e2;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      e1.push_back(static_cast<T>(f_of(i1, x, y)));
      e2.push_back(static_cast<T>(f_of(i2, x, y)));
    }
  auto at = [&](const std::vector<T>& a, int x, int y) {
    return a[static_cast<std::size_t>(std::clamp(y, 0, h - 1)) * w + std::clamp(x, 0, w - 1)];
  };
  std::vector<T> ix(e1.size()), iy(e1.size()), it(e1.size()), u(e1.size(), T(0)), v(e1.size(), T(0));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      const T q = T(0.25);
      ix[i] = q * (at(e1, x + 1, y) - at(e1, x, y) + at(e1, x + 1, y + 1) - at(e1, x, y + 1) + at(e2, x + 1, y) -
                   at(e2, x, y) + at(e2, x + 1, y + 1) - at(e2, x, y + 1));
      iy[i] = q * (at(e1, x, y + 1) - at(e1, x, y) + at(e1, x + 1, y + 1) - at(e1, x + 1, y) + at(e2, x, y + 1) -
                   at(e2, x, y) + at(e2, x + 1, y + 1) - at(e2, x + 1, y));
      it[i] = q * (at(e2, x, y) - at(e1, x, y) + at(e2, x + 1, y) - at(e1, x + 1, y) + at(e2, x, y + 1) -
                   at(e1, x, y + 1) + at(e2, x + 1, y + 1) - at(e1, x + 1, y + 1));
    }
  const T a2 = static_cast<T>(p.alpha * p.alpha), om = static_cast<T>(p.omega);
  auto mean = [&](const std::vector<T>& f, int x, int y) {
    return (at(f, x - 1, y) + at(f, x + 1, y) + at(f, x, y - 1) + at(f, x, y + 1)) / T(6) +
           (at(f, x - 1, y - 1) + at(f, x + 1, y - 1) + at(f, x - 1, y + 1) + at(f, x + 1, y + 1)) / T(12);
  };
  auto step = [&](const std::vector<T>& fu, const std::vector<T>& fv, int x, int y, T& nu, T& nv) {
    const std::size_t i = static_cast<std::size_t>(y) * w + x;
    const T ub = mean(fu, x, y), vb = mean(fv, x, y);
    const T t = (ix[i] * ub + iy[i] * vb + it[i]) / (a2 + ix[i] * ix[i] + iy[i] * iy[i]);
    nu = ub - ix[i] * t;
    nv = vb - iy[i] * t;
  };
  for (int k = 0; k < p.iterations; ++k) {
    if (p.variant == FlowVariant::jacobi) {
      std::vector<T> nu(u.size()), nv(v.size());
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          step(u, v, x, y, nu[static_cast<std::size_t>(y) * w + x], nv[static_cast<std::size_t>(y) * w + x]);
      u.swap(nu);
      v.swap(nv);
      continue;
    }
    const T o = p.variant == FlowVariant::sor ? om : T(1);
    auto relax = [&](int x, int y) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      T gu, gv;
      step(u, v, x, y, gu, gv);
      u[i] = (T(1) - o) * u[i] + o * gu;
      v[i] = (T(1) - o) * v[i] + o * gv;
    };
    if (p.variant == FlowVariant::gauss_seidel_lex) {
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) relax(x, y);
    } else {
      for (int c = 0; c < 4; ++c)
        for (int y = c / 2; y < h; y += 2)
          for (int x = c % 2; x < w; x += 2) relax(x, y);
    }
  }
  Flow out = zero_flow(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      out.u.at<float>(x, y) = static_cast<float>(u[static_cast<std::size_t>(y) * w + x]);
      out.v.at<float>(x, y) = static_cast<float>(v[static_cast<std::size_t>(y) * w + x]);
    }
  return out;
}

/// Differences of two flows: relative L2 over (u, v), max absolute, and non-finite count.
struct FlowDiff {
  double rel_l2 = 0.0;
  double max_abs = 0.0;
  long long non_finite = 0;
  std::string str() const {
    return "rel_l2=" + std::to_string(rel_l2) + " max_abs=" + std::to_string(max_abs) +
           " non_finite=" + std::to_string(non_finite);
  }
};

FlowDiff compare(const Flow& got, const Flow& want) {
  FlowDiff d;
  double num = 0.0, den = 0.0;
  for (int y = 0; y < want.u.height(); ++y)
    for (int x = 0; x < want.u.width(); ++x)
      for (int c = 0; c < 2; ++c) {
        const double g = (c ? got.v : got.u).at<float>(x, y), w = (c ? want.v : want.u).at<float>(x, y);
        if (!std::isfinite(g)) {
          ++d.non_finite;
          continue;
        }
        num += (g - w) * (g - w);
        den += w * w;
        d.max_abs = std::max(d.max_abs, std::fabs(g - w));
      }
  d.rel_l2 = den > 0 ? std::sqrt(num / den) : std::sqrt(num);
  return d;
}

/// Random initial flow in [-1, 1] px.
Flow random_flow(int w, int h, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  return {f32_image(w, h, [&](int, int) { return d(rng); }), f32_image(w, h, [&](int, int) { return d(rng); })};
}

/// A smooth, textured pattern (three plane waves in different directions: no aperture problem).
double pattern(double x, double y) {
  const double k = 2.0 * std::numbers::pi;
  return 0.5 + 0.12 * std::sin(k * (x / 17.0 + y / 29.0)) + 0.12 * std::cos(k * (x / 23.0 - y / 13.0)) +
         0.08 * std::sin(k * (x / 11.0 + 0.3));
}

// ------------------------------------------------------------------ the reference

// (a) I2(x) = I1(x - d): the flow from I1 to I2 is d everywhere. Horn-Schunck recovers it up
// to the linearisation of brightness constancy (error O(|d|^2 |I''| / |I'|)) and the
// derivative stencil; away from the replicate border the mean end-point error is measured
// at 0.0055-0.007 px for |d| = 0.4 px in random directions (1.4-1.7%), bounded at
// 0.02 px (5%).
TEST(FlowReference, SubPixelShiftGivesThatFlow) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(0.0, 2.0 * std::numbers::pi), phase(0.0, 50.0);
  const double a = angle(rng), du = 0.4 * std::cos(a), dv = 0.4 * std::sin(a), px = phase(rng), py = phase(rng);
  SCOPED_TRACE(test::trace("reference", seed, "f32 96x80 shift " + std::to_string(du) + "," + std::to_string(dv)));
  const int w = 96, h = 80, border = 10;
  const HostImage i1 = f32_image(w, h, [&](int x, int y) { return pattern(x + px, y + py); });
  const HostImage i2 = f32_image(w, h, [&](int x, int y) { return pattern(x + px - du, y + py - dv); });
  for (FlowVariant var : {FlowVariant::gauss_seidel, FlowVariant::sor}) {
    SCOPED_TRACE(to_string(var));
    const Flow f = reference_flow(i1, i2, params(var, 300, 0.02, 1.8));
    double sum = 0.0, mean_u = 0.0, mean_v = 0.0;
    int n = 0;
    for (int y = border; y < h - border; ++y)
      for (int x = border; x < w - border; ++x) {
        const double eu = f.u.at<float>(x, y) - du, ev = f.v.at<float>(x, y) - dv;
        sum += std::hypot(eu, ev);
        mean_u += f.u.at<float>(x, y);
        mean_v += f.v.at<float>(x, y);
        ++n;
      }
    const double epe = sum / n;
    std::printf("[ shift    ] %s: interior mean end-point error %.5f px, mean flow (%.4f, %.4f) for (%.2f, %.2f)\n",
                to_string(var), epe, mean_u / n, mean_v / n, du, dv);
    EXPECT_LT(epe, 0.02);
  }
}

// The reference equals the test's own float64 reading of SPEC (written separately above) to
// float64 rounding, stored as f32: at most a few f32 ulps of the flow.
TEST(FlowReference, MatchesIndependentFloat64Reading) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (auto [w, h] : {std::pair{1, 1}, std::pair{1, 9}, std::pair{7, 1}, std::pair{19, 11}})
      for (FlowVariant var :
           {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor, FlowVariant::gauss_seidel_lex}) {
        const HostImage i1 = test::spotty_image(t, w, h, rng), i2 = test::spotty_image(t, w, h, rng);
        SCOPED_TRACE(test::trace("reference", seed, name_of(i1, to_string(var))));
        const FlowParams p = params(var, 25, 0.05, 1.6);
        const FlowDiff d = compare(reference_flow(i1, i2, p), plain_horn_schunck<double>(i1, i2, p));
        EXPECT_EQ(d.non_finite, 0);
        EXPECT_LT(d.rel_l2, 1e-6) << d.str();
      }
}

// (b) The four schemes solve the same linear system, so after enough sweeps they agree. On a
// 23x17 frame with alpha = 0.05 every scheme converges far below f32 resolution within the
// sweeps used (checked: the result moves by < 1e-7 px when the sweeps are doubled), so they
// must agree to f32 storage rounding of flows of a few px: 2e-5 px.
TEST(FlowReference, VariantsConvergeToTheSameFixedPoint) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed, "u16 23x17"));
  std::mt19937_64 rng(seed);
  const HostImage i1 = test::spotty_image(PixelType::u16, 23, 17, rng),
                  i2 = test::spotty_image(PixelType::u16, 23, 17, rng);
  const double alpha = 0.05;
  const Flow gs = reference_flow(i1, i2, params(FlowVariant::gauss_seidel, 3000, alpha));
  const Flow gs2 = reference_flow(i1, i2, params(FlowVariant::gauss_seidel, 6000, alpha));
  ASSERT_LT(compare(gs, gs2).max_abs, 1e-6) << "Gauss-Seidel has not converged: the test proves nothing";
  const Flow jac = reference_flow(i1, i2, params(FlowVariant::jacobi, 6000, alpha));
  const Flow sor = reference_flow(i1, i2, params(FlowVariant::sor, 1500, alpha, 1.7));
  const Flow lex = reference_flow(i1, i2, params(FlowVariant::gauss_seidel_lex, 3000, alpha));
  EXPECT_LT(compare(jac, gs2).max_abs, 2e-5) << "jacobi " << compare(jac, gs2).str();
  EXPECT_LT(compare(sor, gs2).max_abs, 2e-5) << "sor " << compare(sor, gs2).str();
  EXPECT_LT(compare(lex, gs2).max_abs, 2e-5) << "lex " << compare(lex, gs2).str();
  // ... and they do differ on the way there, so the agreement above is not trivial.
  EXPECT_GT(compare(reference_flow(i1, i2, params(FlowVariant::jacobi, 5, alpha)),
                    reference_flow(i1, i2, params(FlowVariant::gauss_seidel, 5, alpha)))
                .max_abs,
            1e-3);
}

// (c) Every Gauss-Seidel sweep (four-colour and raster order) lowers the energy of eq. 9
// (see energy()). Flows are stored as f32 between runs; the drop per sweep stays far above
// that rounding on this frame for the sweeps checked.
TEST(FlowReference, EnergyFallsEveryGaussSeidelSweep) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed, "f32 37x29"));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> phase(0.0, 10.0), noise(-0.01, 0.01);
  const double px = phase(rng), py = phase(rng);
  const HostImage i1 = f32_image(37, 29, [&](int x, int y) { return pattern(x + px, y + py) + noise(rng); });
  const HostImage i2 =
      f32_image(37, 29, [&](int x, int y) { return pattern(x + px - 0.6, y + py + 0.4) + noise(rng); });
  const Grad g = gradients(i1, i2);
  for (FlowVariant var : {FlowVariant::gauss_seidel, FlowVariant::gauss_seidel_lex, FlowVariant::sor}) {
    for (double alpha : {0.02, 0.1}) {
      SCOPED_TRACE(std::string(to_string(var)) + " alpha=" + std::to_string(alpha));
      double previous = energy(g, zero_flow(37, 29), alpha);
      // SOR with omega <= 1 is a damped Gauss-Seidel step: also a descent step.
      const double omega = 0.8;
      for (int k = 1; k <= 30; ++k) {
        const double e = energy(g, reference_flow(i1, i2, params(var, k, alpha, omega)), alpha);
        EXPECT_LT(e, previous) << "sweep " << k;
        previous = e;
      }
    }
  }
}

#if !DAA_KERNELS_ONLY  // RubberWhale and .flo files need daa/io.h (OpenCV)

/// Average end-point error against Middlebury ground truth, unknown (> 1e9) pixels left out.
double end_point_error(const Flow& f, const Flow& truth, long long* counted = nullptr) {
  double sum = 0.0;
  long long n = 0;
  for (int y = 0; y < truth.u.height(); ++y)
    for (int x = 0; x < truth.u.width(); ++x) {
      const float tu = truth.u.at<float>(x, y), tv = truth.v.at<float>(x, y);
      if (!(std::fabs(tu) <= 1e9f && std::fabs(tv) <= 1e9f)) continue;
      sum += std::hypot(double(f.u.at<float>(x, y)) - tu, double(f.v.at<float>(x, y)) - tv);
      ++n;
    }
  if (counted) *counted = n;
  return sum / double(n);
}

const std::string kRubberWhale = DAA_DATA_DIR "/middlebury_rubberwhale";

// (d) RubberWhale (Middlebury): EPE of the defaults (alpha = 0.02, 100 four-colour
// Gauss-Seidel sweeps). An independent float64 reading of SPEC gives 0.37 px there, and
// zero flow 1.26 px. Measured here: gauss_seidel 0.366 px, sor 0.365, jacobi 0.378, lex 0.366
// (printed); asserted: below 0.40 px, and every variant clearly better than zero flow.
TEST(FlowReference, RubberWhaleEndPointError) {
  if (!std::filesystem::exists(kRubberWhale + "/flow10.flo")) GTEST_SKIP() << "no " << kRubberWhale;
  const HostImage i1 = read_image(kRubberWhale + "/frame10.png"), i2 = read_image(kRubberWhale + "/frame11.png");
  const FlowField gt = read_flo(kRubberWhale + "/flow10.flo");
  ASSERT_EQ(gt.u.width(), i1.width());
  ASSERT_EQ(gt.u.height(), i1.height());
  const Flow truth{gt.u, gt.v};
  long long counted = 0;
  const double zero = end_point_error(zero_flow(i1.width(), i1.height()), truth, &counted);
  EXPECT_NEAR(zero, 1.26, 0.01) << "the ground truth is not what the README describes";
  EXPECT_EQ(counted, static_cast<long long>(i1.width()) * i1.height() - 3622);
  const FlowParams defaults;
  std::printf("[ rubber   ] zero flow EPE %.4f px over %lld known pixels\n", zero, counted);
  for (FlowVariant var :
       {FlowVariant::gauss_seidel, FlowVariant::jacobi, FlowVariant::sor, FlowVariant::gauss_seidel_lex}) {
    FlowParams p = defaults;
    p.variant = var;
    const double epe = end_point_error(reference_flow(i1, i2, p), truth);
    std::printf("[ rubber   ] %-16s alpha=%.3g N=%d%s: EPE %.4f px\n", to_string(var), p.alpha, p.iterations,
                var == FlowVariant::sor ? (" omega=" + std::to_string(p.omega).substr(0, 4)).c_str() : "", epe);
    RecordProperty(std::string("epe_") + to_string(var), std::to_string(epe));
    if (var == defaults.variant) {
      EXPECT_LT(epe, 0.40);
    }
    EXPECT_LT(epe, 0.6 * zero) << to_string(var);
  }
}
#endif

// iterations = 0 returns the initial flow bit for bit; a run continued from a stored result
// equals one longer run (to f32 storage of the intermediate).
TEST(FlowReference, InitialFlowIsHonoured) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed, "u8 31x22"));
  std::mt19937_64 rng(seed);
  const HostImage i1 = test::spotty_image(PixelType::u8, 31, 22, rng),
                  i2 = test::spotty_image(PixelType::u8, 31, 22, rng);
  const Flow init = random_flow(31, 22, rng);
  for (FlowVariant var :
       {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor, FlowVariant::gauss_seidel_lex}) {
    SCOPED_TRACE(to_string(var));
    const Flow same = reference_flow(i1, i2, params(var, 0), &init);
    EXPECT_EQ(test::bit_difference(same.u, init.u), "");
    EXPECT_EQ(test::bit_difference(same.v, init.v), "");
    const Flow half = reference_flow(i1, i2, params(var, 7), &init);
    const Flow whole = reference_flow(i1, i2, params(var, 14), &init);
    EXPECT_LT(compare(reference_flow(i1, i2, params(var, 7), &half), whole).max_abs, 1e-5);
    EXPECT_GT(compare(reference_flow(i1, i2, params(var, 14)), whole).max_abs, 1e-3) << "init made no difference";
  }
}

// 16 MP at 2 sweeps. A pixel's result after k four-colour sweeps depends only on inputs
// within 4k + 1 px (SPEC: 4 px per sweep, 1 more for the derivatives), so windows cut from
// the frame with that margin must reproduce the full-frame result bit for bit in their
// interior (windows at the frame's corners share its border, so they match everywhere up
// to the cut). The windows are also checked against the independent float64 reading.
TEST(FlowReference, SixteenMegapixelMatchesWindows) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed, "u8 4096x4096 gauss_seidel N=2"));
  std::mt19937_64 rng(seed);
  const int n = 4096, k = 2, margin = 4 * k + 1, win = 48;
  const HostImage i1 = test::spotty_image(PixelType::u8, n, n, rng), i2 = test::spotty_image(PixelType::u8, n, n, rng);
  const FlowParams p = params(FlowVariant::gauss_seidel, k);
  const Flow full = reference_flow(i1, i2, p);
  std::uniform_int_distribution<int> pos(0, n - win);
  std::vector<std::pair<int, int>> corners = {{0, 0}, {n - win, 0}, {0, n - win}, {n - win, n - win}};
  for (int i = 0; i < 4; ++i) corners.push_back({pos(rng) & ~1, pos(rng) & ~1});  // even: same colours
  for (auto [x0, y0] : corners) {
    SCOPED_TRACE("window at " + std::to_string(x0) + "," + std::to_string(y0));
    auto crop = [&](const HostImage& img) {
      HostImage c(img.type(), win, win);
      for (int y = 0; y < win; ++y)
        for (int x = 0; x < win; ++x) c.at<std::uint8_t>(x, y) = img.at<std::uint8_t>(x0 + x, y0 + y);
      return c;
    };
    const HostImage c1 = crop(i1), c2 = crop(i2);
    const Flow local = reference_flow(c1, c2, p);
    EXPECT_LT(compare(local, plain_horn_schunck<double>(c1, c2, p)).rel_l2, 1e-6);
    long long differ = 0;
    for (int y = 0; y < win; ++y)
      for (int x = 0; x < win; ++x) {
        const bool inside_x = (x0 == 0 || x >= margin) && (x0 + win == n || x < win - margin);
        const bool inside_y = (y0 == 0 || y >= margin) && (y0 + win == n || y < win - margin);
        if (!inside_x || !inside_y) continue;
        differ += local.u.at<float>(x, y) != full.u.at<float>(x0 + x, y0 + y) ||
                  local.v.at<float>(x, y) != full.v.at<float>(x0 + x, y0 + y);
      }
    EXPECT_EQ(differ, 0);
  }
}

// ------------------------------------------------------------------ every backend

// Tolerance of a float32 backend against the float64 reference, from the arithmetic
// (unit roundoff eps = 2^-24 = 6e-8):
// - f(I) rounded to f32 is off by <= eps |E| (|E| <= 1.5 for the f32 test frames); each
//   derivative sums eight such values: |dI| <= 8 * 1.5 * eps ~ 7e-7.
// - u = ubar - Ix (Ix ubar + Iy vbar + It) / (alpha^2 + Ix^2 + Iy^2). In the worst, flat
//   pixel (|grad E| << alpha) a derivative error moves u by |dI| |It| / alpha^2, and |It|
//   reaches 2 on these f32 frames (values in [-0.5, 1.5]): 7e-7 * 2 / 0.02^2 = 3.5e-3 px,
//   the max abs error. (This bound read 1e-3 until session 15, from a typical |It| of 0.5; a
//   sanitizer run in CI met a flat pixel with |It| = 1.65 - f32 53x1 SOR, halide, seed
//   375947151422533300: the v of that 1-row frame, pure smoothing, off by 1.1e-3 px there,
//   relative L2 over the pinned components below 1e-6.)
// - In a typical textured pixel (|grad E| ~ 0.1 >> alpha) the relative error is
//   |dI| / |grad E| ~ 7e-6; the sweeps are contractive, so the ~10 roundings per update
//   (eps each) do not grow but add up over N = 12-20 sweeps to ~ 20 * 10 * eps ~ 1.2e-5:
//   relative L2 error 2e-5.
// So the relative L2 bound holds where the data pin the flow: it is taken over the u of
// pixels with |Ix| >= 5 alpha and the v of pixels with |Iy| >= 5 alpha (0.1, the
// derivation's "typical" pixel); every component keeps the max abs bound. A component the
// data do not pin is smoothing only, and carries a flat pixel's error to its neighbours: in a
// 1-row frame Iy = 0, so v is pure smoothing, and a float32 Iy of ~1e-8 times
// t ~ It / alpha^2 ~ 1e3 at a pixel with Ix ~ 0 moved v by 2e-4 px over ten pixels
// (f32 53x1 SOR on aarch64 Halide: 2.2e-5 relative over the frame, u within 1e-6).
// An IEEE float32 reading of SPEC (plain_horn_schunck<float>) measures ~1e-6 relative L2
// and ~3e-5 px max on these frames, so relaxed-precision device division (a few ulp) fits
// too; FlowTolerance checks that, and that one sweep fewer, alpha 1% off or another scheme
// do not pass.
constexpr double kRelL2Tol = 2e-5;
constexpr double kMaxAbsTol = 3.5e-3;

/// compare() with the relative L2 error taken over the components the data pin (u where
/// |Ix| >= 5 alpha, v where |Iy| >= 5 alpha, see above); max_abs and non_finite over all.
FlowDiff compare_pinned(const Flow& got, const Flow& want, const HostImage& i1, const HostImage& i2, double alpha) {
  FlowDiff d = compare(got, want);
  const Grad g = gradients(i1, i2);
  double num = 0.0, den = 0.0;
  for (int y = 0; y < g.h; ++y)
    for (int x = 0; x < g.w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * g.w + x;
      for (int c = 0; c < 2; ++c) {
        if (std::fabs(c ? g.iy[i] : g.ix[i]) < 5.0 * alpha) continue;
        const double a = (c ? got.v : got.u).at<float>(x, y), b = (c ? want.v : want.u).at<float>(x, y);
        if (!std::isfinite(a)) continue;  // counted by compare()
        num += (a - b) * (a - b);
        den += b * b;
      }
    }
  d.rel_l2 = den > 0 ? std::sqrt(num / den) : std::sqrt(num);
  return d;
}

bool within_tolerance(const FlowDiff& d) {
  return d.non_finite == 0 && d.rel_l2 <= kRelL2Tol && d.max_abs <= kMaxAbsTol;
}

TEST(FlowTolerance, Float32ReadingPassesAndWrongSchemeFails) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (FlowVariant var : {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor}) {
      const HostImage i1 = test::random_image(t, 61, 43, rng), i2 = test::random_image(t, 61, 43, rng);
      SCOPED_TRACE(test::trace("reference", seed, name_of(i1, to_string(var))));
      const FlowParams p = params(var, 20);
      const Flow ref = reference_flow(i1, i2, p);
      const FlowDiff f32 = compare_pinned(plain_horn_schunck<float>(i1, i2, p), ref, i1, i2, p.alpha);
      EXPECT_TRUE(within_tolerance(f32)) << "float32 reading: " << f32.str();
      FlowParams wrong = p;
      wrong.variant = var == FlowVariant::jacobi ? FlowVariant::gauss_seidel : FlowVariant::jacobi;
      EXPECT_FALSE(within_tolerance(compare_pinned(reference_flow(i1, i2, wrong), ref, i1, i2, p.alpha)))
          << "a different scheme passes";
      FlowParams stiffer = p;
      stiffer.alpha *= 1.01;
      EXPECT_FALSE(within_tolerance(compare_pinned(reference_flow(i1, i2, stiffer), ref, i1, i2, p.alpha)))
          << "alpha 1% off passes";
      const FlowParams five = params(var, 5), six = params(var, 6);
      EXPECT_FALSE(
          within_tolerance(compare_pinned(reference_flow(i1, i2, five), reference_flow(i1, i2, six), i1, i2, p.alpha)))
          << "one sweep fewer passes";
    }
}

class FlowBackend : public ::testing::TestWithParam<std::string> {};

/// Runs K4 on a backend with poisoned |w|^2 and mask buffers (u, v carry the initial flow
/// in, so they cannot be poisoned) and returns what it wrote.
struct BackendRun {
  Flow flow;
  HostImage magnitude, mask;
};

BackendRun run_backend(Context& ctx, const HostImage& i1, const HostImage& i2, const FlowParams& p, const Flow& init) {
  const int w = i1.width(), h = i1.height();
  const Image d1 = ctx.upload(i1), d2 = ctx.upload(i2), u = ctx.upload(init.u), v = ctx.upload(init.v);
  Image mag = test::poisoned(ctx, PixelType::f32, w, h), mask = test::poisoned(ctx, PixelType::u8, w, h);
  detail::FlowArgs args{p};
  args.params.want_magnitude = args.params.want_mask = true;
  args.magnitude = &detail::buffer_of(mag);
  args.mask = &detail::buffer_of(mask);
  detail::backend_of(ctx).horn_schunck(detail::buffer_of(d1), detail::buffer_of(d2), detail::buffer_of(u),
                                       detail::buffer_of(v), args);
  return {{ctx.download(u), ctx.download(v)}, ctx.download(mag), ctx.download(mask)};
}

/// |w|^2 is u^2 + v^2 of the returned flow (f32 rounding), the mask is 255 exactly where
/// |w|^2 > tau, else 0.
void check_magnitude_and_mask(const BackendRun& r, double tau) {
  long long bad_mag = 0, bad_mask = 0;
  for (int y = 0; y < r.flow.u.height(); ++y)
    for (int x = 0; x < r.flow.u.width(); ++x) {
      const double u = r.flow.u.at<float>(x, y), v = r.flow.v.at<float>(x, y), m = r.magnitude.at<float>(x, y);
      const double want = u * u + v * v;
      if (!(std::fabs(m - want) <= 4e-7 * want + 1e-30)) ++bad_mag;
      const int mk = r.mask.at<std::uint8_t>(x, y);
      if (mk != (m > tau ? 255 : 0)) ++bad_mask;
    }
  EXPECT_EQ(bad_mag, 0) << "pixels whose |w|^2 is not u^2 + v^2";
  EXPECT_EQ(bad_mask, 0) << "pixels whose mask is not (|w|^2 > tau) * 255";
}

// (f) Every variant, every pixel type, odd sizes, random initial flow, against the reference:
// bit-exact for the reference's own host path, kRelL2Tol / kMaxAbsTol for float32 backends.
TEST_P(FlowBackend, MatchesReference) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const bool exact = GetParam() == "reference";
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (auto [w, h] : test::odd_sizes())
      for (FlowVariant var : {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor}) {
        const HostImage i1 = test::random_image(t, w, h, rng), i2 = test::random_image(t, w, h, rng);
        SCOPED_TRACE(test::trace(GetParam(), seed, name_of(i1, to_string(var))));
        FlowParams p = params(var, 12, 0.02, 1.7);
        p.tau = 0.5;
        const Flow init = random_flow(w, h, rng);
        const BackendRun r = run_backend(ctx, i1, i2, p, init);
        const Flow ref = reference_flow(i1, i2, p, &init);
        if (exact) {
          EXPECT_EQ(test::bit_difference(r.flow.u, ref.u), "");
          EXPECT_EQ(test::bit_difference(r.flow.v, ref.v), "");
        } else {
          const FlowDiff d = compare_pinned(r.flow, ref, i1, i2, p.alpha);
          EXPECT_TRUE(within_tolerance(d)) << d.str();
        }
        check_magnitude_and_mask(r, p.tau);
      }
}

// gauss_seidel_lex is reference-only: other backends reject it as unsupported.
TEST_P(FlowBackend, LexicographicGaussSeidelIsReferenceOnly) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace(GetParam(), seed, "u8 17x13"));
  std::mt19937_64 rng(seed);
  const HostImage i1 = test::random_image(PixelType::u8, 17, 13, rng),
                  i2 = test::random_image(PixelType::u8, 17, 13, rng);
  const FlowParams p = params(FlowVariant::gauss_seidel_lex, 9);
  if (GetParam() == "reference") {
    const FlowResult r = ctx.horn_schunck(ctx.upload(i1), ctx.upload(i2), p);
    const Flow ref = reference_flow(i1, i2, p);
    EXPECT_EQ(test::bit_difference(ctx.download(r.u), ref.u), "");
    EXPECT_EQ(test::bit_difference(ctx.download(r.v), ref.v), "");
    return;
  }
  try {
    ctx.horn_schunck(ctx.upload(i1), ctx.upload(i2), p);
    ADD_FAILURE() << "gauss_seidel_lex accepted by " << GetParam();
  } catch (const Error& e) {
    EXPECT_EQ(e.category(), ErrorCategory::unsupported) << e.what();
  }
}

// (e) Through the public API: the optional initial flow, |w|^2 and the mask.
TEST_P(FlowBackend, ContextInitialFlowMagnitudeAndMask) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace(GetParam(), seed, "u16 45x29"));
  std::mt19937_64 rng(seed);
  const HostImage i1 = test::spotty_image(PixelType::u16, 45, 29, rng),
                  i2 = test::spotty_image(PixelType::u16, 45, 29, rng);
  const Flow init = random_flow(45, 29, rng);
  const Image d1 = ctx.upload(i1), d2 = ctx.upload(i2), iu = ctx.upload(init.u), iv = ctx.upload(init.v);
  FlowParams p = params(FlowVariant::gauss_seidel, 0);
  // iterations = 0 returns the initial flow, and the caller's init images are left as they were.
  FlowResult r = ctx.horn_schunck(d1, d2, p, &iu, &iv);
  EXPECT_EQ(test::bit_difference(ctx.download(r.u), init.u), "");
  EXPECT_EQ(test::bit_difference(ctx.download(r.v), init.v), "");
  p.iterations = 10;
  p.want_magnitude = p.want_mask = true;
  p.tau = 0.3;
  r = ctx.horn_schunck(d1, d2, p, &iu, &iv);
  EXPECT_EQ(test::bit_difference(ctx.download(iu), init.u), "") << "init_u was modified";
  const Flow ref = reference_flow(i1, i2, p, &init);
  const BackendRun got{{ctx.download(r.u), ctx.download(r.v)}, ctx.download(r.magnitude), ctx.download(r.mask)};
  if (GetParam() == "reference") {
    EXPECT_EQ(test::bit_difference(got.flow.u, ref.u), "");
  } else {
    const FlowDiff d = compare_pinned(got.flow, ref, i1, i2, p.alpha);
    EXPECT_TRUE(within_tolerance(d)) << d.str();
  }
  EXPECT_GT(compare(reference_flow(i1, i2, p), ref).max_abs, 1e-3) << "the initial flow made no difference";
  check_magnitude_and_mask(got, p.tau);
  long long on = 0;
  for (int y = 0; y < 29; ++y)
    for (int x = 0; x < 45; ++x) on += got.mask.at<std::uint8_t>(x, y) != 0;
  EXPECT_GT(on, 0);
  EXPECT_LT(on, 45 * 29) << "tau should split this flow";
  // Bad input: mismatched frames and init.
  const Image small = ctx.upload(test::random_image(PixelType::u16, 44, 29, rng));
  EXPECT_THROW(ctx.horn_schunck(d1, small, p), Error);
  EXPECT_THROW(ctx.horn_schunck(d1, d2, p, &iu, nullptr), Error);
}

TEST_P(FlowBackend, SixteenMegapixelFrame) {
  if (GetParam() == "reference") GTEST_SKIP() << "the reference is checked at 16 MP against an independent reading";
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace(GetParam(), seed, "u8 4096x4096 gauss_seidel N=3"));
  std::mt19937_64 rng(seed);
  const HostImage i1 = test::spotty_image(PixelType::u8, 4096, 4096, rng),
                  i2 = test::spotty_image(PixelType::u8, 4096, 4096, rng);
  const FlowParams p = params(FlowVariant::gauss_seidel, 3);
  const FlowResult r = ctx.horn_schunck(ctx.upload(i1), ctx.upload(i2), p);
  const FlowDiff d = compare_pinned({ctx.download(r.u), ctx.download(r.v)}, reference_flow(i1, i2, p), i1, i2, p.alpha);
  EXPECT_TRUE(within_tolerance(d)) << d.str();
}

// Every backend, and every K4 variant each declares (harness.h: backends_and_variants).
INSTANTIATE_TEST_SUITE_P(Backends, FlowBackend, ::testing::ValuesIn(test::backends_and_variants("K4")),
                         test::backend_test_name);

// ------------------------------------------------------------------ .flo files
#if !DAA_KERNELS_ONLY

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("daa_flo_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" + name))
      .string();
}

void write_bytes(const std::string& path, const std::vector<unsigned char>& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

std::vector<unsigned char> read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

template <class F>
void expect_io_error(F&& f, const std::string& needle1, const std::string& needle2) {
  try {
    f();
    ADD_FAILURE() << "no daa::Error (expected one mentioning '" << needle1 << "' and '" << needle2 << "')";
  } catch (const Error& e) {
    EXPECT_EQ(e.category(), ErrorCategory::io) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle1), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle2), std::string::npos) << e.what();
  }
}

// (g) Round trip bit for bit (including Middlebury's "unknown" 1e10 values), and the byte
// layout: magic, width, height, then u, v interleaved.
TEST(FlowFile, RoundTripAndLayout) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("io", seed));
  std::mt19937_64 rng(seed);
  for (auto [w, h] : {std::pair{1, 1}, std::pair{1, 7}, std::pair{13, 1}, std::pair{37, 21}}) {
    Flow f = random_flow(w, h, rng);
    f.u.at<float>(0, 0) = 1e10f;
    const std::string path = temp_path("rt.flo");
    write_flo(path, FlowField{f.u, f.v});
    const std::vector<unsigned char> bytes = read_bytes(path);
    ASSERT_EQ(bytes.size(), 12u + 8u * w * h);
    float magic;
    std::int32_t fw, fh;
    std::memcpy(&magic, bytes.data(), 4);
    std::memcpy(&fw, bytes.data() + 4, 4);
    std::memcpy(&fh, bytes.data() + 8, 4);
    EXPECT_EQ(magic, 202021.25f);
    EXPECT_EQ(fw, w);
    EXPECT_EQ(fh, h);
    float v_last;
    std::memcpy(&v_last, bytes.data() + bytes.size() - 4, 4);
    EXPECT_EQ(v_last, f.v.at<float>(w - 1, h - 1));
    const FlowField back = read_flo(path);
    EXPECT_EQ(test::bit_difference(back.u, f.u), "");
    EXPECT_EQ(test::bit_difference(back.v, f.v), "");
    std::filesystem::remove(path);
  }
}

TEST(FlowFile, BadFilesAreClearErrors) {
  const std::string path = temp_path("bad.flo");
  Flow f = zero_flow(5, 4);
  write_flo(path, FlowField{f.u, f.v});
  const std::vector<unsigned char> good = read_bytes(path);
  expect_io_error([] { read_flo("/nonexistent/dir/x.flo"); }, "/nonexistent/dir/x.flo", "no such file");
  std::vector<unsigned char> b = good;
  b[0] ^= 0x5A;
  write_bytes(path, b);
  expect_io_error([&] { read_flo(path); }, path, "magic");
  b = good;
  b[4] = b[5] = b[6] = b[7] = 0xFF;  // width -1
  write_bytes(path, b);
  expect_io_error([&] { read_flo(path); }, path, "-1x4");
  b = good;
  b[7] = 0x7F;  // width ~2^31
  write_bytes(path, b);
  expect_io_error([&] { read_flo(path); }, path, "outside");
  b = good;
  b.resize(good.size() - 3);
  write_bytes(path, b);
  expect_io_error([&] { read_flo(path); }, path, "truncated");
  b.resize(7);
  write_bytes(path, b);
  expect_io_error([&] { read_flo(path); }, path, "truncated");
  b = good;
  b.push_back(0);
  write_bytes(path, b);
  expect_io_error([&] { read_flo(path); }, path, "trailing");
  std::filesystem::remove(path);
  // A failed write leaves nothing behind.
  expect_io_error(
      [&] {
        write_flo("/nonexistent/dir/out.flo", FlowField{f.u, f.v});
      },
      "/nonexistent/dir/out.flo", "cannot");
  EXPECT_THROW(write_flo(path, FlowField{f.u, HostImage(PixelType::f32, 4, 4)}), Error);
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(FlowFile, ColourPicture) {
  // A flow field sweeping every direction: the picture has the flow's size, a white centre
  // (zero flow), and distinct colours for opposite directions.
  const int n = 41;
  const Flow f{f32_image(n, n, [](int x, int) { return x - 20.0; }),
               f32_image(n, n, [](int, int y) { return y - 20.0; })};
  const std::string path = temp_path("vis.png");
  write_flow_png(path, FlowField{f.u, f.v});
  const HostImage grey = read_image(path);
  EXPECT_EQ(grey.width(), n);
  EXPECT_EQ(grey.height(), n);
  EXPECT_EQ(grey.at<std::uint8_t>(20, 20), 255) << "zero flow should be white";
  EXPECT_NE(grey.at<std::uint8_t>(0, 20), grey.at<std::uint8_t>(40, 20));
  std::filesystem::remove(path);
}
#endif

}  // namespace
}  // namespace daa
