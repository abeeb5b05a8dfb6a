// kernels/horn_schunck/horn_schunck.cl - K4 Horn-Schunck (SPEC.md, IDAAS eqs. 9-11).
//
// OpenCL C 1.2, no extensions. Build options:
//   -DPIXEL=uchar|ushort|float   input frame type; -DSCALE=<1/255 etc> is f(I) = I * (1/max)
//                                done as I / MAXV (see f below)
//   -DSOR=1                      over-relaxed four-colour update (else plain Gauss-Seidel)
//   -DHALO=<h>                   halo of the fused kernels (k for jacobi, 4k for four-colour)
//   -DTILE_W, -DTILE_H           output tile of one work-group in the fused kernels
//
// Algorithm (shared by every path, so the fused tiles and the plain launches do the same
// float operations in the same order): derivatives once (hs_derivatives), then per pixel
// hs_point(mean of the 8 neighbours). FP_CONTRACT is off so no path fuses a multiply-add the
// other does not.
// Schedules: plain = one launch per Jacobi iteration or per colour; fused = a work-group loads
// its tile plus a halo into local memory, runs several iterations there (the valid region
// shrinks one pixel per Jacobi sweep or per colour), and writes back only the tile.
#pragma OPENCL FP_CONTRACT OFF

#ifndef PIXEL
#define PIXEL uchar
#endif
#ifndef PIXEL_MAX
#define PIXEL_MAX 255.0f
#endif
#ifndef HALO
#define HALO 1
#endif
#ifndef TILE_W
#define TILE_W 32
#endif
#ifndef TILE_H
#define TILE_H 32
#endif
typedef PIXEL T;

// f(I): u8 / 255, u16 / 65535, f32 as given.
#ifdef PIXEL_IS_FLOAT
#define F(v) (v)
#else
#define F(v) ((float)(v) / PIXEL_MAX)
#endif

inline float at(__global const T* e, int x, int y, int w, int h) {
  return F(e[(size_t)clamp(y, 0, h - 1) * w + clamp(x, 0, w - 1)]);
}

// Ix, Iy, It over the 2x2x2 cube, reads replicated (Horn & Schunck 1981).
__kernel void hs_derivatives(__global const T* e1, __global const T* e2, int w, int h, __global float* ix,
                             __global float* iy, __global float* it) {
  const int x = get_global_id(0), y = get_global_id(1);
  if (x >= w || y >= h) return;
  const float a00 = at(e1, x, y, w, h), a10 = at(e1, x + 1, y, w, h), a01 = at(e1, x, y + 1, w, h),
              a11 = at(e1, x + 1, y + 1, w, h);
  const float b00 = at(e2, x, y, w, h), b10 = at(e2, x + 1, y, w, h), b01 = at(e2, x, y + 1, w, h),
              b11 = at(e2, x + 1, y + 1, w, h);
  const size_t o = (size_t)y * w + x;
  ix[o] = 0.25f * ((a10 - a00) + (a11 - a01) + (b10 - b00) + (b11 - b01));
  iy[o] = 0.25f * ((a01 - a00) + (a11 - a10) + (b01 - b00) + (b11 - b10));
  it[o] = 0.25f * ((b00 - a00) + (b10 - a10) + (b01 - a01) + (b11 - a11));
}

// The neighbourhood mean: 1/6 of the 4-neighbours + 1/12 of the diagonals.
inline float nbr_mean(float l, float r, float t, float b, float tl, float tr, float bl, float br) {
  return ((l + r) + (t + b)) * (1.0f / 6.0f) + ((tl + tr) + (bl + br)) * (1.0f / 12.0f);
}

// Eq. 11 at one pixel from the means; SOR relaxes towards it from the current value.
inline float2 hs_point(float ub, float vb, float gx, float gy, float gt, float alpha2, float u, float v,
                       float omega) {
  const float t = (gx * ub + gy * vb + gt) / (alpha2 + gx * gx + gy * gy);
  const float un = ub - gx * t, vn = vb - gy * t;
#ifdef SOR
  return (float2)((1.0f - omega) * u + omega * un, (1.0f - omega) * v + omega * vn);
#else
  (void)u;
  (void)v;
  (void)omega;
  return (float2)(un, vn);
#endif
}

// Mean of the 3x3 ring of p in a row-major array of rows `pitch`, with x/y neighbour indices
// already clamped by the caller (the replicate border, or the edge of a fused tile).
#define RING_MEAN(a, xm, x, xp, ym, y, yp, pitch)                                                \
  nbr_mean(a[(y) * (pitch) + (xm)], a[(y) * (pitch) + (xp)], a[(ym) * (pitch) + (x)],           \
           a[(yp) * (pitch) + (x)], a[(ym) * (pitch) + (xm)], a[(ym) * (pitch) + (xp)],           \
           a[(yp) * (pitch) + (xm)], a[(yp) * (pitch) + (xp)])

// ---------------------------------------------------------------- plain path

// One Jacobi sweep: reads (u, v), writes (un, vn).
__kernel void hs_jacobi(__global const float* u, __global const float* v, __global float* un, __global float* vn,
                        __global const float* ix, __global const float* iy, __global const float* it, int w, int h,
                        float alpha2) {
  const int x = get_global_id(0), y = get_global_id(1);
  if (x >= w || y >= h) return;
  const size_t xm = max(x - 1, 0), xp = min(x + 1, w - 1), ym = max(y - 1, 0), yp = min(y + 1, h - 1);
  const float ub = RING_MEAN(u, xm, (size_t)x, xp, ym, (size_t)y, yp, (size_t)w);
  const float vb = RING_MEAN(v, xm, (size_t)x, xp, ym, (size_t)y, yp, (size_t)w);
  const size_t o = (size_t)y * w + x;
  const float2 r = hs_point(ub, vb, ix[o], iy[o], it[o], alpha2, u[o], v[o], 1.0f);
  un[o] = r.x;
  vn[o] = r.y;
}

// One colour c = (x mod 2) + 2 (y mod 2) of a four-colour sweep, in place: no two pixels of a
// colour touch in the 3x3 stencil, so the order inside the launch does not matter.
__kernel void hs_colour(__global float* u, __global float* v, __global const float* ix, __global const float* iy,
                        __global const float* it, int w, int h, float alpha2, float omega, int colour) {
  const int x = 2 * get_global_id(0) + (colour & 1), y = 2 * get_global_id(1) + (colour >> 1);
  if (x >= w || y >= h) return;
  const size_t xm = max(x - 1, 0), xp = min(x + 1, w - 1), ym = max(y - 1, 0), yp = min(y + 1, h - 1);
  const float ub = RING_MEAN(u, xm, (size_t)x, xp, ym, (size_t)y, yp, (size_t)w);
  const float vb = RING_MEAN(v, xm, (size_t)x, xp, ym, (size_t)y, yp, (size_t)w);
  const size_t o = (size_t)y * w + x;
  const float2 r = hs_point(ub, vb, ix[o], iy[o], it[o], alpha2, u[o], v[o], omega);
  u[o] = r.x;
  v[o] = r.y;
}

// ---------------------------------------------------------------- fused path

#define RW_MAX (TILE_W + 2 * HALO)
#define RH_MAX (TILE_H + 2 * HALO)
#define REGION (RW_MAX * RH_MAX)

// The work-group's region: its tile grown by HALO, cut to the image. Inside the region,
// neighbour indices clamp to the region; where the region meets the image border that is
// exactly the replicate border, elsewhere the error stays in the halo (it moves inwards one
// pixel per dependent update, and the halo is as wide as the updates fused).
#define REGION_SETUP                                                                        \
  const int tx0 = get_group_id(0) * TILE_W, ty0 = get_group_id(1) * TILE_H;                 \
  const int rx0 = max(tx0 - HALO, 0), ry0 = max(ty0 - HALO, 0);                             \
  const int rw = min(tx0 + TILE_W + HALO, w) - rx0, rh = min(ty0 + TILE_H + HALO, h) - ry0; \
  const int lx0 = get_local_id(0), ly0 = get_local_id(1);                                   \
  const int lsx = get_local_size(0), lsy = get_local_size(1)

// Loops stride by the 2-D work-group, never divide: an integer division per cell costs more
// than the update on a CPU and does not vectorise.
#define FOR_REGION(x, y, nx, ny) \
  for (int y = ly0; y < (ny); y += lsy) \
    for (int x = lx0; x < (nx); x += lsx)

inline void load_region(__global const float* g, __local float* l, int rx0, int ry0, int rw, int rh, int w, int lx0,
                        int ly0, int lsx, int lsy) {
  FOR_REGION(x, y, rw, rh) l[y * rw + x] = g[(size_t)(ry0 + y) * w + rx0 + x];
}

inline void store_tile(__local const float* l, __global float* g, int rx0, int ry0, int rw, int tx0, int ty0, int w,
                       int h, int lx0, int ly0, int lsx, int lsy) {
  const int tw = min(TILE_W, w - tx0), th = min(TILE_H, h - ty0);
  FOR_REGION(x, y, tw, th) g[(size_t)(ty0 + y) * w + tx0 + x] = l[(ty0 + y - ry0) * rw + (tx0 + x - rx0)];
}

#define LOAD_ALL(uu, vv)                                           \
  load_region(u, uu, rx0, ry0, rw, rh, w, lx0, ly0, lsx, lsy);     \
  load_region(v, vv, rx0, ry0, rw, rh, w, lx0, ly0, lsx, lsy);     \
  load_region(ix, lx, rx0, ry0, rw, rh, w, lx0, ly0, lsx, lsy);    \
  load_region(iy, ly, rx0, ry0, rw, rh, w, lx0, ly0, lsx, lsy);    \
  load_region(it, lt, rx0, ry0, rw, rh, w, lx0, ly0, lsx, lsy);    \
  barrier(CLK_LOCAL_MEM_FENCE)

// `iters` (<= HALO) Jacobi sweeps of one tile in local memory; reads (u, v), writes (un, vn).
__kernel void hs_jacobi_fused(__global const float* u, __global const float* v, __global float* un,
                              __global float* vn, __global const float* ix, __global const float* iy,
                              __global const float* it, int w, int h, float alpha2, int iters) {
  __local float lu[2][REGION], lv[2][REGION], lx[REGION], ly[REGION], lt[REGION];
  REGION_SETUP;
  LOAD_ALL(lu[0], lv[0]);
  int cur = 0;
  for (int i = 0; i < iters; ++i) {
    __local const float* cu = lu[cur];
    __local const float* cv = lv[cur];
    __local float* nu = lu[1 - cur];
    __local float* nv = lv[1 - cur];
    FOR_REGION(x, y, rw, rh) {
      const int xm = max(x - 1, 0), xp = min(x + 1, rw - 1), ym = max(y - 1, 0), yp = min(y + 1, rh - 1);
      const int o = y * rw + x;
      const float ub = RING_MEAN(cu, xm, x, xp, ym, y, yp, rw);
      const float vb = RING_MEAN(cv, xm, x, xp, ym, y, yp, rw);
      const float2 r = hs_point(ub, vb, lx[o], ly[o], lt[o], alpha2, cu[o], cv[o], 1.0f);
      nu[o] = r.x;
      nv[o] = r.y;
    }
    cur = 1 - cur;
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  store_tile(lu[cur], un, rx0, ry0, rw, tx0, ty0, w, h, lx0, ly0, lsx, lsy);
  store_tile(lv[cur], vn, rx0, ry0, rw, tx0, ty0, w, h, lx0, ly0, lsx, lsy);
}

// `iters` (<= HALO / 4) four-colour sweeps of one tile in local memory, in place there;
// reads (u, v), writes (un, vn) so neighbouring tiles still see this launch's input.
__kernel void hs_colour_fused(__global const float* u, __global const float* v, __global float* un,
                              __global float* vn, __global const float* ix, __global const float* iy,
                              __global const float* it, int w, int h, float alpha2, float omega, int iters) {
  __local float lu[REGION], lv[REGION], lx[REGION], ly[REGION], lt[REGION];
  REGION_SETUP;
  LOAD_ALL(lu, lv);
  for (int i = 0; i < iters; ++i) {
    for (int c = 0; c < 4; ++c) {
      // Region cells of colour c (by image parity): first local x/y of that parity, then every other.
      const int ox = ((c & 1) - (rx0 & 1)) & 1, oy = ((c >> 1) - (ry0 & 1)) & 1;
      const int nx = (rw - ox + 1) / 2, ny = (rh - oy + 1) / 2;
      FOR_REGION(kx, ky, nx, ny) {
        const int x = ox + 2 * kx, y = oy + 2 * ky;
        const int xm = max(x - 1, 0), xp = min(x + 1, rw - 1), ym = max(y - 1, 0), yp = min(y + 1, rh - 1);
        const int o = y * rw + x;
        const float ub = RING_MEAN(lu, xm, x, xp, ym, y, yp, rw);
        const float vb = RING_MEAN(lv, xm, x, xp, ym, y, yp, rw);
        const float2 r = hs_point(ub, vb, lx[o], ly[o], lt[o], alpha2, lu[o], lv[o], omega);
        lu[o] = r.x;
        lv[o] = r.y;
      }
      barrier(CLK_LOCAL_MEM_FENCE);
    }
  }
  store_tile(lu, un, rx0, ry0, rw, tx0, ty0, w, h, lx0, ly0, lsx, lsy);
  store_tile(lv, vn, rx0, ry0, rw, tx0, ty0, w, h, lx0, ly0, lsx, lsy);
}

// |w|^2 = u^2 + v^2 and the mask |w|^2 > tau, for the outputs asked for.
__kernel void hs_magnitude(__global const float* u, __global const float* v, __global float* mag,
                           __global uchar* mask, int want_mag, int want_mask, float tau, int count) {
  const int i = get_global_id(0);
  if (i >= count) return;
  const float m2 = u[i] * u[i] + v[i] * v[i];
  if (want_mag) mag[i] = m2;
  if (want_mask) mask[i] = m2 > tau ? 255 : 0;
}
