// kernels/fit/fit.comp - K3 (SPEC.md, Stage 2a, eqs. 2-3): grid-search Gaussian fit and the
// 19-value shape descriptor, one work group per candidate, float32.
// Algorithm (SPEC): window V = f(Ĩ(cx+u, cy+v)), mean μ, centre (u0, v0) = argmax |V - μ|
// (first in raster order). For every (σx, σy) of the grid, b and s solve the 2x2 normal
// equations on the mean-centred window V' = V - μ (ΣV' = 0); T is separable, so with 1-D
// templates g_k(t) = exp(-t²/(2σk²)), t in [-2r, 2r] (uploaded once per plan):
//   ΣT = n Sx Sy, ΣT² = n² Sxx Syy, ΣTV' = n Σ_v g_y(v-v0) P_x(v), P_x(v) = Σ_u g_x(u-u0) V'(u,v)
// with n = 1 / (2π σx σy). SSE = ΣV'² - s ΣTV' ranks the cells (ties: smaller σx index,
// then σy); the winner's SSE is then summed from its residuals D = G* - V, as SPEC asks.
// ΣTV' is summed in a centred basis (see project()): well conditioned for wide σ.
// Schedule: thread kx of the group owns σx index kx (its projection P_x in registers) and
// scans every σy; thread 0 does the float sums (mean, ΣV'², winner, residual sums) so every
// sum has a fixed order, and the exact passes (integer sums, argmax, scaling, centring) run
// a window row per thread: results do not depend on the thread count.
#version 450

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int RAD = 7;     // r
layout(constant_id = 2) const int NSIG = 15;   // K, <= the work-group size
layout(constant_id = 3) const int PIXEL = 0;   // 0 u8, 1 u16, 2 f32

const int SIDE = 2 * RAD + 1;
const int N = SIDE * SIDE;
const int SPAN = 4 * RAD + 1;
const int OUT = 24;  // floats per fit, see the host's FitRecord

layout(std430, set = 0, binding = 0) readonly buffer Frame { uint frame[]; };
layout(std430, set = 0, binding = 1) readonly buffer Points { ivec2 points[]; };
// sigmas[K], then g[K * (4r + 1)] (one runtime array: a member after a spec-sized array
// would have an offset that specialisation cannot fix).
layout(std430, set = 0, binding = 2) readonly buffer Templates { float tpl[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Result { float result[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;
  int count;   // candidates up to this index (this dispatch: first .. count - 1)
  int first;  // also the candidate index of the first bound Points / Result entry
} pc;

shared float win[N];          // V - μ
shared float best_sse[NSIG];
shared int best_ky[NSIG];
// Thread kx's ΣTV'/n, det/n², Sx and Sy at its best ky: thread 0 takes the winner's from
// here (the same values it would recompute).
shared float best_stv[NSIG], best_det[NSIG], best_sx[NSIG], best_sy[NSIG];
shared float mu_s;
shared int centre_s;
shared float v2_s;                   // ΣV'²
shared float sy_s[NSIG], vary_s[NSIG];  // slice_sums(k, v0)
// Per window row: integer sum, first argmax of |V - μ| (index, value).
shared int row_isum[SIDE], row_arg[SIDE], row_top_i[SIDE];
shared float row_top_f[SIDE];
shared int isum_s;

// The raw pixel: the integer value for u8/u16 (exact in float), the value for f32.
float raw(int x, int y) {
  const uint i = uint(clamp(y, 0, pc.height - 1) * pc.stride + clamp(x, 0, pc.width - 1));
  if (PIXEL == 0) return float((frame[i >> 2] >> ((i & 3u) * 8u)) & 0xffu);
  if (PIXEL == 1) return float((frame[i >> 1] >> ((i & 1u) * 16u)) & 0xffffu);
  return uintBitsToFloat(frame[i]);
}

float g(int k, int t) { return tpl[NSIG + k * SPAN + t + 2 * RAD]; }
float sigma(int k) { return tpl[k]; }

// 1-D template sums over the window for σ index k and centre offset c: a = Σ g,
// var = Σ (g - a / SIDE)² (two passes: no cancellation).
void slice_sums(int k, int c, out float a, out float var) {
  a = 0.0;
  for (int t = -RAD; t <= RAD; ++t) a += g(k, t - c);
  var = 0.0;
  for (int t = -RAD; t <= RAD; ++t) {
    const float d = g(k, t - c) - a / float(SIDE);
    var += d * d;
  }
}

// det / n² of the normal equations, N ΣT² - (ΣT)² = n² (N A B - a² b²) with A = Σgx², written
// as S² varx vary + S (varx b² + vary a²) (S = SIDE): a sum of positive terms, where the
// textbook form loses most digits for wide σ on a small window (T nearly constant).
float det_n2(float a, float varx, float b, float vary) {
  return float(SIDE) * float(SIDE) * varx * vary + float(SIDE) * (varx * b * b + vary * a * a);
}

// ΣTV' / n in a centred basis. With g = ḡ + d (ḡ the window mean of the 1-D template, d
// centred) and ΣV' = 0:
//   ΣTV'/n = Σ_v dy(v) [Px(v) + ḡx R(v)] + ḡy Σ_v Px(v),  Px(v) = Σ_u dx(u) V'(u,v),
// R(v) the row sums of V'. The plain Σ gx gy V' sums terms of size ḡx ḡy |V'| to a result
// that, for σ wide against the window (T nearly flat, r = 1), is far smaller: float32 lost
// most digits of s there. Here every term is of the result's own order.
float Q[SIDE];  // Px(v) + ḡx R(v), for the σx index last projected
float Sx;       // Σ_v Px(v)

void project(int kx, int u0, float sx) {
  const float mean_x = sx / float(SIDE);
  // dx(u) once, not per row: every storage-buffer read is a per-lane loop on lavapipe.
  float dx[SIDE];
  for (int u = 0; u < SIDE; ++u) dx[u] = g(kx, u - RAD - u0) - mean_x;
  Sx = 0.0;
  for (int v = 0; v < SIDE; ++v) {
    float p = 0.0, row = 0.0;
    for (int u = 0; u < SIDE; ++u) {
      const float w = win[v * SIDE + u];
      p += dx[u] * w;
      row += w;
    }
    Q[v] = p + mean_x * row;
    Sx += p;
  }
}

float stv_n(int ky, int v0, float sy) {
  const float mean_y = sy / float(SIDE);
  float t = 0.0;
  for (int v = 0; v < SIDE; ++v) t += (g(ky, v - RAD - v0) - mean_y) * Q[v];
  return t + mean_y * Sx;
}

float log_ratio(float s, float b_ref) { return log(max(s, 1e-6) / b_ref); }

void main() {
  const int cand = pc.first + int(gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x);
  if (cand >= pc.count) return;  // uniform per group: safe before barriers
  const int lid = int(gl_LocalInvocationID.x);
  const ivec2 c = points[cand - pc.first];

  const int T = int(gl_WorkGroupSize.x);
  for (int i = lid; i < N; i += T) win[i] = raw(c.x + i % SIDE - RAD, c.y + i / SIDE - RAD);
  barrier();
  // Mean and centre. The passes over the window run a row per thread where they are exact
  // whatever the split (integer sums, first-argmax per row then across rows, elementwise
  // scaling and centring); the float sums stay sequential on thread 0, so every result is
  // the same for any group size (every shared read is a per-lane loop on lavapipe: the
  // serial passes were half of a candidate's time).
  // Centre: argmax |V - μ|, first in raster order. For u8/u16 it is found exactly in
  // integers (|N raw - Σ raw| <= 4225 * 65535 * 2 < 2^31): a float μ would break exact
  // ties V_i + V_j = 2μ at random.
  if (PIXEL != 2) {
    for (int v = lid; v < SIDE; v += T) {
      int rs = 0;
      for (int u = 0; u < SIDE; ++u) rs += int(win[v * SIDE + u]);
      row_isum[v] = rs;
    }
    barrier();
    if (lid == 0) {
      int total = 0;
      for (int v = 0; v < SIDE; ++v) total += row_isum[v];
      isum_s = total;
    }
    barrier();
    const int isum = isum_s;
    const float scale = PIXEL == 0 ? 255.0 : 65535.0;
    for (int v = lid; v < SIDE; v += T) {
      int top = -1, arg = 0;
      for (int u = 0; u < SIDE; ++u) {
        const int i = v * SIDE + u;
        const int d = abs(N * int(win[i]) - isum);
        if (d > top) {
          top = d;
          arg = i;
        }
        win[i] = win[i] / scale;
      }
      row_top_i[v] = top;
      row_arg[v] = arg;
    }
    barrier();
  }
  if (lid == 0) {
    if (PIXEL != 2) {
      int top = -1, arg = 0;
      for (int v = 0; v < SIDE; ++v)
        if (row_top_i[v] > top) {
          top = row_top_i[v];
          arg = row_arg[v];
        }
      centre_s = arg;
    }
    float sum = 0.0;
    for (int i = 0; i < N; ++i) sum += win[i];
    float mu = sum / float(N);
    // One correction pass: the float mean is off by up to ~N eps; without this Σ(V - μ)
    // would not be 0 and the constant offset it leaves could not be fitted by b.
    float rest = 0.0;
    for (int i = 0; i < N; ++i) rest += win[i] - mu;
    mu += rest / float(N);
    mu_s = mu;
  }
  barrier();
  const float mu = mu_s;
  for (int v = lid; v < SIDE; v += T) {
    float top = -1.0;
    int arg = 0;
    for (int u = 0; u < SIDE; ++u) {
      const int i = v * SIDE + u;
      if (PIXEL == 2) {
        const float d = abs(win[i] - mu);
        if (d > top) {
          top = d;
          arg = i;
        }
      }
      win[i] -= mu;
    }
    row_top_f[v] = top;
    row_arg[v] = arg;
  }
  barrier();
  if (lid == 0) {
    if (PIXEL == 2) {
      float top = -1.0;
      int arg = 0;
      for (int v = 0; v < SIDE; ++v)
        if (row_top_f[v] > top) {
          top = row_top_f[v];
          arg = row_arg[v];
        }
      centre_s = arg;
    }
    float v2 = 0.0;
    for (int i = 0; i < N; ++i) v2 += win[i] * win[i];
    v2_s = v2;
  }
  barrier();
  const int u0 = centre_s % SIDE - RAD, v0 = centre_s / SIDE - RAD;
  // The σy slice sums once per group (thread k for σ index k), not per σx thread.
  if (lid < NSIG) slice_sums(lid, v0, sy_s[lid], vary_s[lid]);
  barrier();

  if (lid < NSIG) {
    const int kx = lid;
    float sx, varx;
    slice_sums(kx, u0, sx, varx);
    const float v2 = v2_s;
    project(kx, u0, sx);
    float best = 0.0, best_stv_k = 0.0, best_det_k = 0.0, best_sy_k = 0.0;
    int arg = -1;
    for (int ky = 0; ky < NSIG; ++ky) {
      const float sy = sy_s[ky], vary = vary_s[ky];
      const float stv = stv_n(ky, v0, sy);
      const float det = det_n2(sx, varx, sy, vary);
      // s = N ΣTV' / det; SSE = ΣV'² - s ΣTV' = ΣV'² - N (ΣTV'/n)² / (det/n²).
      const float sse = v2 - float(N) * stv * stv / det;
      if (arg < 0 || sse < best) {
        best = sse;
        arg = ky;
        best_stv_k = stv;
        best_det_k = det;
        best_sy_k = sy;
      }
    }
    best_sse[kx] = best;
    best_ky[kx] = arg;
    best_stv[kx] = best_stv_k;
    best_det[kx] = best_det_k;
    best_sx[kx] = sx;
    best_sy[kx] = best_sy_k;
  }
  barrier();
  if (lid != 0) return;

  int kx = 0;
  for (int k = 1; k < NSIG; ++k)
    if (best_sse[k] < best_sse[kx]) kx = k;
  const int ky = best_ky[kx];
  const float sgx = sigma(kx), sgy = sigma(ky);
  const float n = 1.0 / (6.283185307179586 * sgx * sgy);
  // The winner's b', s from its scan's sums, then its residuals.
  const float sx = best_sx[kx], sy = best_sy[kx];
  const float s = float(N) * best_stv[kx] / (n * best_det[kx]);
  const float bc = -n * sx * sy * s / float(N);
  const float b = bc + mu_s;
  float gxw[SIDE], gyw[SIDE];  // the winner's 1-D templates over the window, read once
  for (int t = 0; t < SIDE; ++t) {
    gxw[t] = g(kx, t - RAD - u0);
    gyw[t] = g(ky, t - RAD - v0);
  }

  // Regions: 0 UL, 1 UR, 2 LL, 3 LR, 4 C (C = |u|, |v| <= floor(r/2)).
  float sp[5] = float[5](0.0, 0.0, 0.0, 0.0, 0.0), sm[5] = float[5](0.0, 0.0, 0.0, 0.0, 0.0);
  float sse = 0.0;
  const int half_r = RAD / 2;
  for (int v = -RAD; v <= RAD; ++v)
    for (int u = -RAD; u <= RAD; ++u) {
      // D = G* - V = (b' + s T) - V' (μ cancels).
      const float d = bc + s * n * gxw[u + RAD] * gyw[v + RAD] - win[(v + RAD) * SIDE + u + RAD];
      sse += d * d;
      const float dp = max(d, 0.0), dm = max(-d, 0.0);
      int reg = -1;
      if (u < 0 && v < 0) reg = 0;
      if (u > 0 && v < 0) reg = 1;
      if (u < 0 && v > 0) reg = 2;
      if (u > 0 && v > 0) reg = 3;
      if (reg >= 0) {
        sp[reg] += dp;
        sm[reg] += dm;
      }
      if (abs(u) <= half_r && abs(v) <= half_r) {
        sp[4] += dp;
        sm[4] += dm;
      }
    }
  const float bref = max(abs(b), 1e-6);
  float pmin = sp[0], pmax = sp[0], mmin = sm[0], mmax = sm[0];
  for (int k = 1; k < 5; ++k) {
    pmin = min(pmin, sp[k]);
    pmax = max(pmax, sp[k]);
    mmin = min(mmin, sm[k]);
    mmax = max(mmax, sm[k]);
  }
  const int o = (cand - pc.first) * OUT;
  result[o + 0] = b;
  result[o + 1] = s;
  result[o + 2] = sgx;
  result[o + 3] = sgy;
  result[o + 4] = (bref + abs(s) * n) / bref;
  result[o + 5] = log_ratio(pmin, bref);
  result[o + 6] = log_ratio(pmax, bref);
  result[o + 7] = log_ratio(mmin, bref);
  result[o + 8] = log_ratio(mmax, bref);
  for (int k = 0; k < 5; ++k) {
    result[o + 9 + k] = log_ratio(sp[k], bref);
    result[o + 14 + k] = log_ratio(sm[k], bref);
  }
  result[o + 19] = sse;
  result[o + 20] = float(u0);
  result[o + 21] = float(v0);
  result[o + 22] = float(kx);
  result[o + 23] = float(ky);
}
