// backends/reference/horn_schunck.cpp - K4, Horn-Schunck optical flow (SPEC.md K4, IDAAS
// eqs. 9-11), written to read like SPEC.
//
// Everything is computed in float64 and only the result is stored as f32. This function is
// the truth that float32 backends are measured against, so its own rounding has to sit far
// below their tolerance: the derivatives are differences of nearly equal intensities, and the
// convergence tests run thousands of sweeps. u and v stay in double across iterations
// (converted from f32 once on entry and back once on return).
#include <algorithm>
#include <cstddef>
#include <vector>

#include "flow_field.h"
#include "reference.h"

namespace daa::reference {
namespace {

/// ū(x,y) = 1/6 [u(x±1,y) + u(x,y±1)] + 1/12 [u(x±1,y±1)], replicate at the border.
double neighbour_mean(const Field& f, int x, int y) {
  const double edges = f.clamped(x - 1, y) + f.clamped(x + 1, y) + f.clamped(x, y - 1) + f.clamped(x, y + 1);
  const double corners =
      f.clamped(x - 1, y - 1) + f.clamped(x + 1, y - 1) + f.clamped(x - 1, y + 1) + f.clamped(x + 1, y + 1);
  return edges / 6.0 + corners / 12.0;
}

/// Ix, Iy, It of every pixel over the 2x2x2 cube (Horn & Schunck 1981), all reads replicate.
struct Derivatives {
  Field ix, iy, it;
  Derivatives(int w, int h) : ix(w, h), iy(w, h), it(w, h) {}
};

Derivatives derivatives(ConstImageView i1, ConstImageView i2) {
  Derivatives d(i1.width, i1.height);
  for (int y = 0; y < i1.height; ++y)
    for (int x = 0; x < i1.width; ++x) {
      auto e1 = [&](int dx, int dy) { return intensity_clamped(i1, x + dx, y + dy); };
      auto e2 = [&](int dx, int dy) { return intensity_clamped(i2, x + dx, y + dy); };
      d.ix.at(x, y) = 0.25 * (e1(1, 0) - e1(0, 0) + e1(1, 1) - e1(0, 1) + e2(1, 0) - e2(0, 0) + e2(1, 1) - e2(0, 1));
      d.iy.at(x, y) = 0.25 * (e1(0, 1) - e1(0, 0) + e1(1, 1) - e1(1, 0) + e2(0, 1) - e2(0, 0) + e2(1, 1) - e2(1, 0));
      d.it.at(x, y) = 0.25 * (e2(0, 0) - e1(0, 0) + e2(1, 0) - e1(1, 0) + e2(0, 1) - e1(0, 1) + e2(1, 1) - e1(1, 1));
    }
  return d;
}

/// The state of one solve: derivatives, alpha^2, and the flow being iterated.
struct Solver {
  const Field& ix;
  const Field& iy;
  const Field& it;
  double alpha2;
  Field& u;
  Field& v;

  /// Eq. 11 at (x, y) from the current neighbourhood means: the Gauss-Seidel value u_GS.
  void update(const Field& from_u, const Field& from_v, int x, int y, double& u_new, double& v_new) const {
    const double ubar = neighbour_mean(from_u, x, y);
    const double vbar = neighbour_mean(from_v, x, y);
    const double gx = ix.at(x, y), gy = iy.at(x, y), gt = it.at(x, y);
    const double t = (gx * ubar + gy * vbar + gt) / (alpha2 + gx * gx + gy * gy);
    u_new = ubar - gx * t;
    v_new = vbar - gy * t;
  }

  /// In-place update of one pixel, over-relaxed by omega (omega = 1: plain Gauss-Seidel).
  void relax(int x, int y, double omega) {
    double ugs = 0.0, vgs = 0.0;
    update(u, v, x, y, ugs, vgs);
    u.at(x, y) = (1.0 - omega) * u.at(x, y) + omega * ugs;
    v.at(x, y) = (1.0 - omega) * v.at(x, y) + omega * vgs;
  }

  /// jacobi: every pixel of sweep k+1 reads only sweep-k values.
  void jacobi_sweep(Field& next_u, Field& next_v) {
    for (int y = 0; y < u.height; ++y)
      for (int x = 0; x < u.width; ++x) update(u, v, x, y, next_u.at(x, y), next_v.at(x, y));
    std::swap(u, next_u);
    std::swap(v, next_v);
  }

  /// gauss_seidel / sor: colours c = (x mod 2) + 2 (y mod 2) in order 0, 1, 2, 3, in place,
  /// so each colour reads the newest values. No two pixels of one colour share a 3x3
  /// stencil, so the order within a colour does not matter.
  void coloured_sweep(double omega) {
    for (int c = 0; c < 4; ++c)
      for (int y = c / 2; y < u.height; y += 2)
        for (int x = c % 2; x < u.width; x += 2) relax(x, y, omega);
  }

  /// gauss_seidel_lex: classic raster-order Gauss-Seidel, in place.
  void lex_sweep() {
    for (int y = 0; y < u.height; ++y)
      for (int x = 0; x < u.width; ++x) relax(x, y, 1.0);
  }
};

Field load(ConstImageView f) {
  Field out(f.width, f.height);
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x) out.at(x, y) = f.row<float>(y)[x];
  return out;
}

void store(const Field& f, ImageView out) {
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x) out.row<float>(y)[x] = static_cast<float>(f.at(x, y));
}

}  // namespace

void horn_schunck_sweeps(const Field& ix, const Field& iy, const Field& it, Field& u, Field& v,
                         const FlowParams& params) {
  Solver s{ix, iy, it, params.alpha * params.alpha, u, v};
  // Jacobi's second buffer (the in-place variants need none).
  const bool jacobi = params.variant == FlowVariant::jacobi;
  Field next_u(jacobi ? u.width : 0, jacobi ? u.height : 0), next_v(next_u.width, next_u.height);
  for (int k = 0; k < params.iterations; ++k) {
    switch (params.variant) {
      case FlowVariant::jacobi:
        s.jacobi_sweep(next_u, next_v);
        break;
      case FlowVariant::gauss_seidel:
        s.coloured_sweep(1.0);
        break;
      case FlowVariant::sor:
        s.coloured_sweep(params.omega);
        break;
      case FlowVariant::gauss_seidel_lex:
        s.lex_sweep();
        break;
    }
  }
}

void horn_schunck(ConstImageView i1, ConstImageView i2, ImageView u, ImageView v, const FlowParams& params) {
  const Derivatives d = derivatives(i1, i2);
  Field fu = load(u), fv = load(v);
  horn_schunck_sweeps(d.ix, d.iy, d.it, fu, fv, params);
  store(fu, u);
  store(fv, v);
}

}  // namespace daa::reference
