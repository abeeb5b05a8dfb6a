// kernels/fit/fit.cl - K3 (SPEC.md): template grid search with separable Gaussians, optional
// Levenberg-Marquardt refinement, and the 19-value residual descriptor, float32.
//
// OpenCL C 1.2, no extensions. Build options:
//   -DPIXEL=uchar|ushort|float, -DPIXEL_MAX=255.0f|65535.0f (integer types), -DPIXEL_IS_FLOAT
//   -DR=<r> (window half-size), -DK=<sigma_count> (grid size): fixed array sizes and loops
//
// Algorithm as the reference (backends/reference/fit.cpp) states it, including its choices:
// centred window, first raster argmax of |V - mu| as centre, per-sigma 1-D slice sums and
// row projections so each grid cell costs one N-term dot product, normal-equation SSE for
// the search (strictly smaller wins, kx outer, ky inner), the winner's SSE from residuals.
// Levenberg-Marquardt refinement (m > 0) is not here: the host runs it in float64 from the
// grid cell and the window this kernel returns (refine < 0), see backends/opencl/fit.cpp for why.
// Schedule: one work-item per candidate (candidate lists are short; the frame stays on the
// device and the templates were uploaded once with the plan).
#ifndef PIXEL
#define PIXEL uchar
#endif
#ifndef PIXEL_MAX
#define PIXEL_MAX 255.0f
#endif
#ifndef R
#define R 7
#endif
#ifndef K
#define K 15
#endif
typedef PIXEL T;

#define N (2 * R + 1)
#define SPAN (4 * R + 1)
#define EPS 1e-6f
#define TWO_PI 6.283185307179586f
#define OUT_STRIDE 24

#ifdef PIXEL_IS_FLOAT
#define F(v) (v)
#else
#define F(v) ((float)(v) / PIXEL_MAX)
#endif

// The model's template rows for grid cell (kx, ky) at centre (u0, v0), from the 1-D templates
// the grid search used (T is separable: 2N exponentials' worth of table reads, not N^2
// exponentials), and its amplitude s / (2 pi sx sy).
inline void model_rows(__global const float* g, __global const float* sigmas, int kx, int ky, int u0, int v0,
                       float s, float* tx, float* ty, float* amp) {
  for (int t = -R; t <= R; ++t) {
    tx[t + R] = g[kx * SPAN + 2 * R + t - u0];
    ty[t + R] = g[ky * SPAN + 2 * R + t - v0];
  }
  *amp = s / (TWO_PI * sigmas[kx] * sigmas[ky]);
}

// Residual SSE of the model (bc, amp, rows tx, ty) on the centred window.
inline float residual_sse(const float* vc, const float* tx, const float* ty, float bc, float amp) {
  float sse = 0.0f;
  for (int v = 0; v < N; ++v)
    for (int u = 0; u < N; ++u) {
      const float d = bc + amp * tx[u] * ty[v] - vc[v * N + u];
      sse += d * d;
    }
  return sse;
}

// stv[kx * K + ky] = sum_v g_ky(v - v0) sum_u g_kx(u - u0) Vc(u, v): the two contractions of
// the grid search (separability: K N^2 + K^2 N products, not K^2 N^2).
#if N <= 16 && K <= 16
// 16-lane vectors: the first contraction across the window's rows v (lanes), the second
// across ky (lanes), each a broadcast multiply-add per term (one work-item per candidate
// leaves nothing else for a CPU device to vectorise; scalar: 6.5 ms per 1000 fits on PoCL).
inline void contractions(const float* vc, int u0, int v0, __global const float* g, float* stv) {
  float cols[N * 16];  // cols[u * 16 + v] = Vc(u, v); lanes v >= N are 0
  for (int u = 0; u < N; ++u) {
    for (int v = 0; v < N; ++v) cols[u * 16 + v] = vc[v * N + u];
    for (int v = N; v < 16; ++v) cols[u * 16 + v] = 0.0f;
  }
  float proj[K * 16];  // proj[k * 16 + v] = sum_u g_k(u - u0) Vc(u, v)
  for (int k = 0; k < K; ++k) {
    __global const float* gk = g + k * SPAN + 2 * R - R - u0;  // gk[u] = g_k(u - R - u0)
    float16 acc = (float16)(0.0f);
    for (int u = 0; u < N; ++u) acc = mad((float16)(gk[u]), vload16(u, cols), acc);
    vstore16(acc, k, proj);
  }
  float rows[N * 16];  // rows[v * 16 + ky] = g_ky(v - v0); lanes ky >= K are 0
  for (int v = 0; v < N; ++v) {
    for (int ky = 0; ky < K; ++ky) rows[v * 16 + ky] = g[ky * SPAN + 2 * R + v - R - v0];
    for (int ky = K; ky < 16; ++ky) rows[v * 16 + ky] = 0.0f;
  }
  for (int kx = 0; kx < K; ++kx) {
    float16 acc = (float16)(0.0f);
    for (int v = 0; v < N; ++v) acc = mad((float16)(proj[kx * 16 + v]), vload16(v, rows), acc);
    float out[16];
    vstore16(acc, 0, out);
    for (int ky = 0; ky < K; ++ky) stv[kx * K + ky] = out[ky];
  }
}
#else
inline void contractions(const float* vc, int u0, int v0, __global const float* g, float* stv) {
  float proj[K * N];
  for (int k = 0; k < K; ++k) {
    __global const float* gk = g + k * SPAN + 2 * R;  // gk[d] = g_k(d), d in [-2R, 2R]
    for (int v = -R; v <= R; ++v) {
      float acc = 0.0f;
      for (int u = -R; u <= R; ++u) acc += gk[u - u0] * vc[(v + R) * N + (u + R)];
      proj[k * N + (v + R)] = acc;
    }
  }
  for (int kx = 0; kx < K; ++kx)
    for (int ky = 0; ky < K; ++ky) {
      __global const float* gy = g + ky * SPAN + 2 * R;
      float acc = 0.0f;
      for (int v = -R; v <= R; ++v) acc += gy[v - v0] * proj[kx * N + (v + R)];
      stv[kx * K + ky] = acc;
    }
}
#endif

// Grid search for centre (u0, v0): per-sigma slice sums and the contractions (separability),
// then the normal equations of the centred window (sum Vc = 0) per cell; the normal-equation
// SSE picks the cell (strictly smaller wins, kx outer, ky inner), as the reference.
inline void grid_search(const float* vc, float vc2, int u0, int v0, __global const float* g,
                        __global const float* sigmas, int* kx_out, int* ky_out, float* sx_out, float* sy_out,
                        float* bc_out, float* s_out) {
  float sx1[K], sx2[K], sy1[K], sy2[K], stv_cells[K * K];
  for (int k = 0; k < K; ++k) {
    __global const float* gk = g + k * SPAN + 2 * R;  // gk[d] = g_k(d), d in [-2R, 2R]
    float a1 = 0.0f, a2 = 0.0f, b1 = 0.0f, b2 = 0.0f;
    for (int t = -R; t <= R; ++t) {
      const float gx = gk[t - u0], gy = gk[t - v0];
      a1 += gx;
      a2 += gx * gx;
      b1 += gy;
      b2 += gy * gy;
    }
    sx1[k] = a1;
    sx2[k] = a2;
    sy1[k] = b1;
    sy2[k] = b2;
  }
  contractions(vc, u0, v0, g, stv_cells);
  // Per cell, with T's scale c = 1 / (2 pi sx sy) taken out (st = c a, stt = c^2 b, stv = c e):
  // det = c^2 (N b - a^2) and SSE = Vc2 - N e^2 / (N b - a^2), one division a cell; s and b for
  // the winner only.
  const float cnt = (float)(N * N);
  float best_sse = 0.0f;
  int bx = 0, by = 0;
  for (int kx = 0; kx < K; ++kx)
    for (int ky = 0; ky < K; ++ky) {
      const float a = sx1[kx] * sy1[ky], e = stv_cells[kx * K + ky];
      const float det = cnt * (sx2[kx] * sy2[ky]) - a * a;
      const float sse = det > 0.0f ? vc2 - cnt * e * e / det : vc2;
      if ((kx == 0 && ky == 0) || sse < best_sse) {
        best_sse = sse;
        bx = kx;
        by = ky;
      }
    }
  const float sxv = sigmas[bx], syv = sigmas[by];
  const float c = 1.0f / (TWO_PI * sxv * syv);
  const float st = c * sx1[bx] * sy1[by], stt = c * c * sx2[bx] * sy2[by];
  const float stv = stv_cells[bx * K + by] * c;
  const float det = cnt * stt - st * st;
  float s = 0.0f, bc = 0.0f;
  if (det > 0.0f) {
    s = cnt * stv / det;
    bc = -s * st / cnt;
  }
  *kx_out = bx;
  *ky_out = by;
  *sx_out = sxv;
  *sy_out = syv;
  *bc_out = bc;
  *s_out = s;
}

__kernel void fit(__global const T* frame, int w, int h, __global const int* points, int count,
                  __global const float* g, __global const float* sigmas, int refine, __global float* out,
                  __global float* windows) {
  const int i = get_global_id(0);
  if (i >= count) return;
  const int cx = points[2 * i], cy = points[2 * i + 1];

  // Window through the replicate border, mean, centred copy. Integer frames centre exactly:
  // Vc = (N V - S) / (N max) from integer sums, so a flat window is exactly 0 and equal
  // distances from the mean stay equal. f32 frames subtract the candidate's value first
  // (a flat window then sums exact zeros).
  float vc[N * N];
  float mu;
#ifdef PIXEL_IS_FLOAT
  {
    const float ref = frame[(size_t)cy * w + cx];
    float sum = 0.0f;
    for (int v = -R; v <= R; ++v)
      for (int u = -R; u <= R; ++u) {
        const float d = frame[(size_t)clamp(cy + v, 0, h - 1) * w + clamp(cx + u, 0, w - 1)] - ref;
        vc[(v + R) * N + (u + R)] = d;
        sum += d;
      }
    const float dmu = sum / (float)(N * N);
    mu = ref + dmu;
    for (int k = 0; k < N * N; ++k) vc[k] -= dmu;
  }
#else
  {
    int raw[N * N];
    int sum = 0;
    for (int v = -R; v <= R; ++v)
      for (int u = -R; u <= R; ++u) {
        const int val = frame[(size_t)clamp(cy + v, 0, h - 1) * w + clamp(cx + u, 0, w - 1)];
        raw[(v + R) * N + (u + R)] = val;
        sum += val;
      }
    mu = (float)sum / ((float)(N * N) * PIXEL_MAX);
    // A reciprocal keeps both properties (0 stays 0, equal numerators equal) at one multiply.
    const float inv = 1.0f / ((float)(N * N) * PIXEL_MAX);
    for (int k = 0; k < N * N; ++k) vc[k] = (float)(N * N * raw[k] - sum) * inv;
  }
#endif
  // Windows for the host's float64 refinement (refine < 0 asks for them, see backends/opencl/fit.cpp).
  if (refine < 0)
    for (int v = -R; v <= R; ++v)
      for (int u = -R; u <= R; ++u)
        windows[(size_t)i * N * N + (v + R) * N + (u + R)] =
            (float)frame[(size_t)clamp(cy + v, 0, h - 1) * w + clamp(cx + u, 0, w - 1)];
  float vc2 = 0.0f;
  float top = 0.0f;
  for (int k = 0; k < N * N; ++k) {
    vc2 += vc[k] * vc[k];
    top = fmax(top, fabs(vc[k]));
  }

  // Centre: argmax |V - mu|, first in raster order. Integer windows centre exactly (above), so
  // |Vc| ranks as the reference's |V - mu| does: the first maximum is the centre. An f32
  // window's Vc carries two roundings (<= 2 ulp of the top); pixels within 4 ulp of the top
  // may rank either way in the float64 reference, so each such centre (the first pixel of each
  // distinct value) is searched and the smallest residual SSE wins (ties: first in raster
  // order) - never worse than the reference's pick at the grid, the same pick where it is clear.
  // (A wider margin, 1e-6, let distinct pixels compete: the other centre then won the grid and
  // lost after the refinement, by 1 % of SSE, against the reference's.)
  // The first centre's residual is computed only when a second one competes (one centre is
  // the rule); the descriptor pass below sums the winner's SSE in the same order either way.
#ifdef PIXEL_IS_FLOAT
  const float near_top = top * 0x1p-21f;
#else
  const float near_top = 0.0f;
#endif
  int u0 = -R, v0 = -R, best_kx = 0, best_ky = 0, centres = 0;
  float bsx = sigmas[0], bsy = sigmas[0], bbc = 0.0f, bs = 0.0f, best_res = INFINITY;
  for (int cv = -R; cv <= R; ++cv)
    for (int cu = -R; cu <= R; ++cu) {
      const int at = (cv + R) * N + (cu + R);
      if (!(fabs(vc[at]) >= top - near_top)) continue;
#ifndef PIXEL_IS_FLOAT
      if (centres) continue;  // exact: only the first maximum
#endif
      // Equal pixel values tie exactly in the reference too: only the first of them counts.
      bool repeat = false;
      for (int k = 0; k < at && !repeat; ++k) repeat = vc[k] == vc[at];
      if (repeat) continue;
      int kx_c, ky_c;
      float sx_c, sy_c, bc_c, s_c;
      grid_search(vc, vc2, cu, cv, g, sigmas, &kx_c, &ky_c, &sx_c, &sy_c, &bc_c, &s_c);
      float tx[N], ty[N], amp;
      if (++centres == 2) {
        model_rows(g, sigmas, best_kx, best_ky, u0, v0, bs, tx, ty, &amp);
        best_res = residual_sse(vc, tx, ty, bbc, amp);
      }
      float res = -INFINITY;  // the first centre wins until a second one is measured
      if (centres > 1) {
        model_rows(g, sigmas, kx_c, ky_c, cu, cv, s_c, tx, ty, &amp);
        res = residual_sse(vc, tx, ty, bc_c, amp);
      }
      if (res < best_res) {
        best_res = res;
        u0 = cu;
        v0 = cv;
        best_kx = kx_c;
        best_ky = ky_c;
        bsx = sx_c;
        bsy = sy_c;
        bbc = bc_c;
        bs = s_c;
      }
    }

  // Residual D = G* - V: its SSE (as residual_sse sums it), and half-sign sums per region
  // (UL, UR, LL, LR, C) from each row's sums over u < 0, u > 0 and |u| <= R / 2.
  float sse = 0.0f, pos[5] = {0}, neg[5] = {0};
  const int hr = R / 2;  // ("half" is a type in OpenCL C)
  float tx[N], ty[N], amp;
  model_rows(g, sigmas, best_kx, best_ky, u0, v0, bs, tx, ty, &amp);
  for (int v = -R; v <= R; ++v) {
    float dp[N], dn[N];
    for (int u = 0; u < N; ++u) {
      const float d = bbc + amp * tx[u] * ty[v + R] - vc[(v + R) * N + u];
      sse += d * d;
      dp[u] = fmax(0.0f, d);
      dn[u] = fmax(0.0f, -d);
    }
    float lp = 0.0f, ln = 0.0f, rp = 0.0f, rn = 0.0f, cp = 0.0f, cn = 0.0f;
    for (int u = 0; u < R; ++u) lp += dp[u], ln += dn[u];
    for (int u = R + 1; u < N; ++u) rp += dp[u], rn += dn[u];
    for (int u = R - hr; u <= R + hr; ++u) cp += dp[u], cn += dn[u];
    if (v != 0) {
      const int k = v < 0 ? 0 : 2;
      pos[k] += lp, neg[k] += ln, pos[k + 1] += rp, neg[k + 1] += rn;
    }
    if (abs(v) <= hr) pos[4] += cp, neg[4] += cn;
  }
  const float b = bbc + mu;
  const float bden = fmax(fabs(b), EPS);
  float pmin = pos[0], pmax = pos[0], nmin = neg[0], nmax = neg[0];
  for (int k = 1; k < 5; ++k) {
    pmin = fmin(pmin, pos[k]);
    pmax = fmax(pmax, pos[k]);
    nmin = fmin(nmin, neg[k]);
    nmax = fmax(nmax, neg[k]);
  }
#define SLOG(s) log(fmax((s), EPS) / bden)
  __global float* o = out + (size_t)i * OUT_STRIDE;
  o[0] = b;
  o[1] = bs;
  o[2] = bsx;
  o[3] = bsy;
  o[4] = (bden + fabs(bs) / (TWO_PI * bsx * bsy)) / bden;
  o[5] = SLOG(pmin);
  o[6] = SLOG(pmax);
  o[7] = SLOG(nmin);
  o[8] = SLOG(nmax);
  for (int k = 0; k < 5; ++k) {
    o[9 + k] = SLOG(pos[k]);
    o[14 + k] = SLOG(neg[k]);
  }
  o[19] = sse;
  o[20] = (float)u0;
  o[21] = (float)v0;
  o[22] = (float)best_kx;
  o[23] = (float)best_ky;
}
