// kernels/pyramid_flow/pyramid_flow.cl - K5's device steps (SPEC K5): range, normalise,
// Gaussian blur (rows, columns), 2x2 reduction, bilinear prolongation, central differences
// and the bicubic warp with It. The K4 sweeps are horn_schunck.cl's own kernels.
//
// OpenCL C 1.2, no extensions. Build option -DPIXEL=uchar|ushort|float (with -DPIXEL_MAX or
// -DPIXEL_IS_FLOAT) types the frames of pf_range / pf_normalise; every other image is float.
// All reads go through the replicate border. FP_CONTRACT is off, as in horn_schunck.cl.
#pragma OPENCL FP_CONTRACT OFF

#ifndef PIXEL
#define PIXEL uchar
#endif
#ifndef PIXEL_MAX
#define PIXEL_MAX 255.0f
#endif
typedef PIXEL T;
#ifdef PIXEL_IS_FLOAT
#define F(v) (v)
#else
#define F(v) ((float)(v) / PIXEL_MAX)
#endif

inline size_t idx(int x, int y, int w) { return (size_t)y * w + x; }
inline float rd(__global const float* f, int x, int y, int w, int h) {
  return f[idx(clamp(x, 0, w - 1), clamp(y, 0, h - 1), w)];
}

// Raw min and max of two frames: each work-group writes its pair to partial[2 * group]; the
// host combines the groups (a few hundred values) and applies f(I) in double.
__kernel void pf_range(__global const T* a, __global const T* b, int n, __global float* partial,
                       __local float* lmin, __local float* lmax) {
  const int lid = get_local_id(0), ls = get_local_size(0);
  float mn = (float)a[0], mx = mn;
  for (int i = get_global_id(0); i < n; i += get_global_size(0)) {
    const float x = (float)a[i], y = (float)b[i];
    mn = fmin(mn, fmin(x, y));
    mx = fmax(mx, fmax(x, y));
  }
  lmin[lid] = mn;
  lmax[lid] = mx;
  barrier(CLK_LOCAL_MEM_FENCE);
  for (int s = ls / 2; s > 0; s /= 2) {
    if (lid < s) {
      lmin[lid] = fmin(lmin[lid], lmin[lid + s]);
      lmax[lid] = fmax(lmax[lid], lmax[lid + s]);
    }
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  if (lid == 0) {
    partial[2 * get_group_id(0)] = lmin[0];
    partial[2 * get_group_id(0) + 1] = lmax[0];
  }
}

// (f(I) - lo) / (hi - lo).
__kernel void pf_normalise(__global const T* in, __global float* out, int n, float lo, float range) {
  const int i = get_global_id(0);
  if (i < n) out[i] = (F(in[i]) - lo) / range;
}

// One pass of the separable blur along x (pf_blur_rows) or y (pf_blur_cols); weights[0..2r].
__kernel void pf_blur_rows(__global const float* in, __global float* out, int w, int h, __constant float* g,
                           int r) {
  const int x = get_global_id(0), y = get_global_id(1);
  if (x >= w || y >= h) return;
  float s = 0.0f;
  for (int t = -r; t <= r; ++t) s += g[t + r] * rd(in, x + t, y, w, h);
  out[idx(x, y, w)] = s;
}

__kernel void pf_blur_cols(__global const float* in, __global float* out, int w, int h, __constant float* g,
                           int r) {
  const int x = get_global_id(0), y = get_global_id(1);
  if (x >= w || y >= h) return;
  float s = 0.0f;
  for (int t = -r; t <= r; ++t) s += g[t + r] * rd(in, x, y + t, w, h);
  out[idx(x, y, w)] = s;
}

// The 2x2 mean onto ceil(w/2) x ceil(h/2).
__kernel void pf_reduce(__global const float* in, __global float* out, int w, int h, int ow, int oh) {
  const int x = get_global_id(0), y = get_global_id(1);
  if (x >= ow || y >= oh) return;
  out[idx(x, y, ow)] = 0.25f * (((rd(in, 2 * x, y * 2, w, h) + rd(in, 2 * x + 1, 2 * y, w, h)) +
                                 rd(in, 2 * x, 2 * y + 1, w, h)) +
                                rd(in, 2 * x + 1, 2 * y + 1, w, h));
}

// fine = 2 * bilinear(coarse, (x - 1/2) / 2, (y - 1/2) / 2).
__kernel void pf_prolong(__global const float* c, int cw, int ch, __global float* fine, int w, int h) {
  const int x = get_global_id(0), y = get_global_id(1);
  if (x >= w || y >= h) return;
  const float px = (x - 0.5f) * 0.5f, py = (y - 0.5f) * 0.5f;
  const float x0 = floor(px), y0 = floor(py), fx = px - x0, fy = py - y0;
  const int ix = (int)x0, iy = (int)y0;
  const float top = (1.0f - fx) * rd(c, ix, iy, cw, ch) + fx * rd(c, ix + 1, iy, cw, ch);
  const float bot = (1.0f - fx) * rd(c, ix, iy + 1, cw, ch) + fx * rd(c, ix + 1, iy + 1, cw, ch);
  fine[idx(x, y, w)] = 2.0f * ((1.0f - fy) * top + fy * bot);
}

// Central differences.
__kernel void pf_gradient(__global const float* b, __global float* bx, __global float* by, int w, int h) {
  const int x = get_global_id(0), y = get_global_id(1);
  if (x >= w || y >= h) return;
  bx[idx(x, y, w)] = 0.5f * (rd(b, x + 1, y, w, h) - rd(b, x - 1, y, w, h));
  by[idx(x, y, w)] = 0.5f * (rd(b, x, y + 1, w, h) - rd(b, x, y - 1, w, h));
}

// Keys' cubic convolution weights (a = -0.5) of the taps -1, 0, 1, 2 at fraction t.
inline float4 keys(float t) {
  const float t2 = t * t, t3 = t2 * t;
  return (float4)(-0.5f * t3 + t2 - 0.5f * t, 1.5f * t3 - 2.5f * t2 + 1.0f, -1.5f * t3 + 2.0f * t2 + 0.5f * t,
                  0.5f * t3 - 0.5f * t2);
}

// Bicubic B, Bx, By at (x + u, y + v) into Ix, Iy and It = Bw - A - Ix u - Iy v. The 16 taps'
// clamped offsets are shared by the three images.
__kernel void pf_warp(__global const float* a, __global const float* b, __global const float* bx,
                      __global const float* by, __global const float* u, __global const float* v,
                      __global float* ix, __global float* iy, __global float* it, int w, int h) {
  const int x = get_global_id(0), y = get_global_id(1);
  if (x >= w || y >= h) return;
  const size_t o = idx(x, y, w);
  const float uu = u[o], vv = v[o];
  const float px = x + uu, py = y + vv;
  // Far outside the frame every tap is the replicated corner; clamp first so the int
  // conversion stays defined for any flow.
  const float x0 = floor(clamp(px, -4.0f, (float)w + 4.0f)), y0 = floor(clamp(py, -4.0f, (float)h + 4.0f));
  const float4 wx = keys(clamp(px, -4.0f, (float)w + 4.0f) - x0), wy = keys(clamp(py, -4.0f, (float)h + 4.0f) - y0);
  const int ix0 = (int)x0, iy0 = (int)y0;
  int cx[4], cy[4];
  for (int i = 0; i < 4; ++i) {
    cx[i] = clamp(ix0 - 1 + i, 0, w - 1);
    cy[i] = clamp(iy0 - 1 + i, 0, h - 1);
  }
  const float wxs[4] = {wx.x, wx.y, wx.z, wx.w}, wys[4] = {wy.x, wy.y, wy.z, wy.w};
  float sb = 0.0f, sx = 0.0f, sy = 0.0f;
  for (int j = 0; j < 4; ++j) {
    float rb = 0.0f, rx = 0.0f, ry = 0.0f;
    for (int i = 0; i < 4; ++i) {
      const size_t k = idx(cx[i], cy[j], w);
      rb += wxs[i] * b[k];
      rx += wxs[i] * bx[k];
      ry += wxs[i] * by[k];
    }
    sb += wys[j] * rb;
    sx += wys[j] * rx;
    sy += wys[j] * ry;
  }
  ix[o] = sx;
  iy[o] = sy;
  it[o] = ((sb - a[o]) - sx * uu) - sy * vv;
}
