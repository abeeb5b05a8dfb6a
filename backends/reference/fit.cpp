// backends/reference/fit.cpp - K3 reference: template grid search, optional Levenberg-Marquardt
// refinement, residual shape descriptor (SPEC.md K3). Float64 throughout: this is the truth
// the float32 backends are compared with, so it should carry no rounding of its own worth
// mentioning (the window sums are of at most 65^2 terms of size <= 1).
//
// Choices SPEC leaves open, fixed here (backends must make the same ones):
// - Grid ties: a cell replaces the best only when its SSE is strictly smaller, scanning
//   sigma_x index outer, sigma_y index inner, so the smallest (kx, then ky) wins a tie. The
//   grid selection uses the normal-equation SSE (sum Vc^2 - s * sum T Vc, exact in float64
//   up to rounding); only the winner's reported SSE is summed from its residuals.
// - A degenerate template (N sum T^2 - (sum T)^2 <= 0, i.e. T constant over the window, which
//   needs sigma ~ 1e8 px) has no slope: s = 0, b = mu.
// - Refinement keeps the centre (u0, v0) fixed; it moves (sigma_x, sigma_y, b, s) only.
//   Damping is Marquardt's: (J^T J + lambda diag(J^T J)) delta = -J^T r, which is invariant
//   to the very different scales of sigma, b and s (a diagonal entry that is zero, e.g. the
//   sigma columns when s = 0, is raised to 1e-12 * the largest one so the system stays
//   regular; its gradient is zero too, so the step there is zero).
// - Each of the m steps is one trial: a rejected step counts as a step. So m bounds the work
//   exactly (no inner retry loop) and the result never depends on a convergence test. A trial
//   is accepted iff its SSE (summed from residuals) is strictly smaller than the current one,
//   so refinement never increases the SSE. lambda is held in [1e-20, 1e20] so that long runs
//   of rejects (m up to 1000) cannot overflow it to inf.
// - sigma is clamped to [sigma_min / 2, 2 sigma_max] after each trial step, before its SSE is
//   evaluated.
#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <numbers>
#include <vector>

#include "reference.h"

namespace daa::reference {
namespace {

constexpr double kEps = 1e-6;  // SPEC's epsilon in the logs and SBR

// The mean-centred window Vc(u, v) = V(u, v) - mu, u, v in [-r, r], stored at [(v+r)*n + u+r].
struct Window {
  int r = 0, n = 0;
  double mu = 0.0;
  std::vector<double> vc;
  double at(int u, int v) const { return vc[static_cast<std::size_t>(v + r) * n + (u + r)]; }
};

// The model on the centred window: G - mu = bc + s * exp(-x^2/(2 sx^2) - y^2/(2 sy^2)) / (2 pi sx sy).
struct Model {
  double sx = 1, sy = 1, bc = 0, s = 0;
};

double template_value(double x, double y, double sx, double sy) {
  return std::exp(-x * x / (2 * sx * sx) - y * y / (2 * sy * sy)) / (2 * std::numbers::pi * sx * sy);
}

double residual_sse(const Window& w, int u0, int v0, const Model& m) {
  double sse = 0.0;
  for (int v = -w.r; v <= w.r; ++v)
    for (int u = -w.r; u <= w.r; ++u) {
      const double d = m.bc + m.s * template_value(u - u0, v - v0, m.sx, m.sy) - w.at(u, v);
      sse += d * d;
    }
  return sse;
}

// m LM trials on (sx, sy, bc, s) with the centre fixed; see the file comment for the choices.
Model refine(const Window& w, int u0, int v0, Model cur, double cur_sse, int steps, double sigma_lo, double sigma_hi) {
  double lambda = 1e-3;
  for (int it = 0; it < steps; ++it) {
    Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
    Eigen::Vector4d jtr = Eigen::Vector4d::Zero();
    for (int v = -w.r; v <= w.r; ++v)
      for (int u = -w.r; u <= w.r; ++u) {
        const double x = u - u0, y = v - v0;
        const double t = template_value(x, y, cur.sx, cur.sy);
        // dG/dsx = s T (x^2/sx^3 - 1/sx), likewise for sy; dG/db = 1; dG/ds = T.
        const Eigen::Vector4d j(cur.s * t * (x * x / (cur.sx * cur.sx * cur.sx) - 1 / cur.sx),
                                cur.s * t * (y * y / (cur.sy * cur.sy * cur.sy) - 1 / cur.sy), 1.0, t);
        const double res = cur.bc + cur.s * t - w.at(u, v);
        jtj += j * j.transpose();
        jtr += j * res;
      }
    Eigen::Vector4d diag = jtj.diagonal();
    const double floor = 1e-12 * diag.maxCoeff();
    for (int i = 0; i < 4; ++i) diag[i] = std::max(diag[i], floor);
    const Eigen::Matrix4d a = jtj + lambda * Eigen::Matrix4d(diag.asDiagonal());
    const Eigen::Vector4d delta = a.colPivHouseholderQr().solve(-jtr);
    Model trial{std::clamp(cur.sx + delta[0], sigma_lo, sigma_hi), std::clamp(cur.sy + delta[1], sigma_lo, sigma_hi),
                cur.bc + delta[2], cur.s + delta[3]};
    const double trial_sse = residual_sse(w, u0, v0, trial);
    if (std::isfinite(trial_sse) && trial_sse < cur_sse) {
      cur = trial;
      cur_sse = trial_sse;
      lambda = std::max(lambda / 10, 1e-20);
    } else {
      lambda = std::min(lambda * 10, 1e20);
    }
  }
  return cur;
}

Fit finish(const Window& w, Point at, int u0, int v0, Model best, int best_kx, int best_ky, const FitParams& p);

}  // namespace

Fit fit(ConstImageView frame, Point at, const detail::FitTemplates& t) {
  const FitParams& p = t.params;
  const int r = p.r, n = 2 * r + 1, span = t.span(), kcount = p.sigma_count;
  const double count = static_cast<double>(n) * n;

  // Window through the replicate boundary, its mean, and the centred copy.
  Window w;
  w.r = r;
  w.n = n;
  w.vc.resize(static_cast<std::size_t>(n) * n);
  double sum = 0.0;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u) {
      const double value = intensity_clamped(frame, at.x + u, at.y + v);
      w.vc[static_cast<std::size_t>(v + r) * n + (u + r)] = value;
      sum += value;
    }
  w.mu = sum / count;
  double vc2 = 0.0;  // sum Vc^2, for the grid's normal-equation SSE
  for (double& value : w.vc) {
    value -= w.mu;
    vc2 += value * value;
  }

  // Centre: first (raster order) argmax |V - mu|. For integer frames the comparison is made
  // exactly, as |N I - sum I| in integers: two pixels equally far from the mean are a tie
  // that SPEC gives to the first, which float rounding of V - mu would decide by accident.
  int u0 = -r, v0 = -r;
  if (frame.type == PixelType::f32) {
    for (int v = -r; v <= r; ++v)
      for (int u = -r; u <= r; ++u)
        if (std::abs(w.at(u, v)) > std::abs(w.at(u0, v0))) {
          u0 = u;
          v0 = v;
        }
  } else {
    auto raw = [&](int u, int v) {
      const int x = std::clamp(at.x + u, 0, frame.width - 1), y = std::clamp(at.y + v, 0, frame.height - 1);
      return frame.type == PixelType::u8 ? static_cast<long long>(frame.row<std::uint8_t>(y)[x])
                                         : static_cast<long long>(frame.row<std::uint16_t>(y)[x]);
    };
    long long total = 0;
    for (int v = -r; v <= r; ++v)
      for (int u = -r; u <= r; ++u) total += raw(u, v);
    const long long nn = static_cast<long long>(n) * n;
    long long best_dev = -1;
    for (int v = -r; v <= r; ++v)
      for (int u = -r; u <= r; ++u) {
        const long long dev = std::llabs(nn * raw(u, v) - total);
        if (dev > best_dev) {
          best_dev = dev;
          u0 = u;
          v0 = v;
        }
      }
  }

  // 1-D template value of grid sigma k at offset d in [-2r, 2r].
  auto g = [&](int k, int d) { return t.g[static_cast<std::size_t>(k) * span + (d + 2 * r)]; };

  // Per sigma index: the slice sums over the window (sum g, sum g^2) along x (centre u0) and
  // along y (centre v0), and the row projections P_k(v) = sum_u g_k(u - u0) Vc(u, v).
  std::vector<double> sx1(kcount), sx2(kcount), sy1(kcount), sy2(kcount);
  std::vector<double> proj(static_cast<std::size_t>(kcount) * n);
  for (int k = 0; k < kcount; ++k) {
    for (int i = -r; i <= r; ++i) {
      sx1[k] += g(k, i - u0);
      sx2[k] += g(k, i - u0) * g(k, i - u0);
      sy1[k] += g(k, i - v0);
      sy2[k] += g(k, i - v0) * g(k, i - v0);
    }
    for (int v = -r; v <= r; ++v) {
      double acc = 0.0;
      for (int u = -r; u <= r; ++u) acc += g(k, u - u0) * w.at(u, v);
      proj[static_cast<std::size_t>(k) * n + (v + r)] = acc;
    }
  }

  // Grid search. T = c gx gy with c = 1 / (2 pi sx sy); on the centred window (sum Vc = 0)
  // the normal equations [N, ST; ST, STT] [bc; s] = [0; STV] give
  // s = N STV / (N STT - ST^2), bc = -s ST / N, SSE = sum Vc^2 - s STV.
  int best_kx = 0, best_ky = 0;
  double best_sse = 0.0;
  Model best;
  bool have_best = false;
  for (int kx = 0; kx < kcount; ++kx)
    for (int ky = 0; ky < kcount; ++ky) {
      const double sxv = t.sigmas[kx], syv = t.sigmas[ky];
      const double c = 1.0 / (2 * std::numbers::pi * sxv * syv);
      const double st = c * sx1[kx] * sy1[ky], stt = c * c * sx2[kx] * sy2[ky];
      double stv = 0.0;
      for (int v = -r; v <= r; ++v) stv += g(ky, v - v0) * proj[static_cast<std::size_t>(kx) * n + (v + r)];
      stv *= c;
      const double det = count * stt - st * st;
      Model m{sxv, syv, 0.0, 0.0};
      if (det > 0) {
        m.s = count * stv / det;
        m.bc = -m.s * st / count;
      }
      const double sse = vc2 - m.s * stv;
      if (!have_best || sse < best_sse) {
        have_best = true;
        best_sse = sse;
        best = m;
        best_kx = kx;
        best_ky = ky;
      }
    }

  return finish(w, at, u0, v0, best, best_kx, best_ky, p);
}

namespace {

// The float64 end of every K3 fit: the winner's SSE from its residuals, the optional
// refinement, the residual descriptor.
Fit finish(const Window& w, Point at, int u0, int v0, Model best, int best_kx, int best_ky, const FitParams& p) {
  const int r = w.r, kcount = p.sigma_count;
  double sse = residual_sse(w, u0, v0, best);
  if (p.refine > 0) {
    const double sigma_max = p.sigma_min + (kcount - 1) * p.sigma_step;
    best = refine(w, u0, v0, best, sse, p.refine, p.sigma_min / 2, 2 * sigma_max);
    sse = residual_sse(w, u0, v0, best);
  }

  // Residual D = G* - V over the window, half-sign sums per region (window coordinates).
  enum { UL, UR, LL, LR, C, kRegions };
  std::array<double, kRegions> pos{}, neg{};
  const int half = r / 2;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u) {
      const double d = best.bc + best.s * template_value(u - u0, v - v0, best.sx, best.sy) - w.at(u, v);
      const double dp = std::max(0.0, d), dn = std::max(0.0, -d);
      auto add = [&](int region) {
        pos[region] += dp;
        neg[region] += dn;
      };
      if (u < 0 && v < 0) add(UL);
      if (u > 0 && v < 0) add(UR);
      if (u < 0 && v > 0) add(LL);
      if (u > 0 && v > 0) add(LR);
      if (std::abs(u) <= half && std::abs(v) <= half) add(C);
    }

  const double b = best.bc + w.mu;
  const double bden = std::max(std::abs(b), kEps);
  auto slog = [&](double sum_y) { return std::log(std::max(sum_y, kEps) / bden); };
  const double sbr = (bden + std::abs(best.s) / (2 * std::numbers::pi * best.sx * best.sy)) / bden;

  Fit out;
  out.x = at.x;
  out.y = at.y;
  out.descriptor = {b,
                    best.s,
                    best.sx,
                    best.sy,
                    sbr,
                    slog(*std::min_element(pos.begin(), pos.end())),
                    slog(*std::max_element(pos.begin(), pos.end())),
                    slog(*std::min_element(neg.begin(), neg.end())),
                    slog(*std::max_element(neg.begin(), neg.end())),
                    slog(pos[UL]),
                    slog(pos[UR]),
                    slog(pos[LL]),
                    slog(pos[LR]),
                    slog(pos[C]),
                    slog(neg[UL]),
                    slog(neg[UR]),
                    slog(neg[LL]),
                    slog(neg[LR]),
                    slog(neg[C])};
  out.sse = sse;
  out.u0 = u0;
  out.v0 = v0;
  out.sigma_x_index = best_kx;
  out.sigma_y_index = best_ky;
  return out;
}

}  // namespace

void refine_fit(std::span<const double> window, Fit& f, const detail::FitTemplates& t) {
  const FitParams& p = t.params;
  const int r = p.r, n = 2 * r + 1;
  Window w;
  w.r = r;
  w.n = n;
  w.vc.assign(window.begin(), window.end());
  double sum = 0.0;
  for (double value : w.vc) sum += value;
  w.mu = sum / (static_cast<double>(n) * n);
  for (double& value : w.vc) value -= w.mu;
  // The grid cell's closed-form (bc, s) again, in float64 (SPEC's 2x2 normal equations).
  Model m{t.sigmas[f.sigma_x_index], t.sigmas[f.sigma_y_index], 0.0, 0.0};
  double st = 0, stt = 0, stv = 0;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u) {
      const double tv = template_value(u - f.u0, v - f.v0, m.sx, m.sy);
      st += tv;
      stt += tv * tv;
      stv += tv * w.at(u, v);
    }
  const double count = static_cast<double>(n) * n, det = count * stt - st * st;
  if (det > 0) {
    m.s = count * stv / det;
    m.bc = -m.s * st / count;
  }
  f = finish(w, Point{f.x, f.y}, f.u0, f.v0, m, f.sigma_x_index, f.sigma_y_index, p);
}

void refine_fits(ConstImageView frame, std::span<Fit> fits, const detail::FitTemplates& t) {
  const int r = t.params.r, n = 2 * r + 1;
  std::vector<double> window(static_cast<std::size_t>(n) * n);
  for (Fit& f : fits) {
    for (int v = -r; v <= r; ++v)
      for (int u = -r; u <= r; ++u)
        window[static_cast<std::size_t>(v + r) * n + (u + r)] = intensity_clamped(frame, f.x + u, f.y + v);
    refine_fit(window, f, t);
  }
}

}  // namespace daa::reference
