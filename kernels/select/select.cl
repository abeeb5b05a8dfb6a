// kernels/select/select.cl - K2 (SPEC.md): p is a candidate iff mask(p) != 0, R(p) > T, and
// every other p' of the (2q+1)^2 window inside the image has R(p') < R(p), or R(p') == R(p)
// with p' after p in raster order.
//
// OpenCL C 1.2, no extensions. Build options: -DPIXEL=uchar|ushort|float.
// The threshold arrives in the map's own units (the host's SelectArgs): an int for integer
// maps (clamped by the host to [-1, 65535]), a float for f32 maps, so R > T is the same
// comparison the reference makes.
//
// Compaction: a candidate takes a slot with one global atomic_inc and stores (raster index,
// R bits). Slot order depends on scheduling, so the host sorts the (small) list by the SPEC
// key (R descending, then raster index) - a total order on distinct positions, hence the
// same list on every run. Capacity never overflows: candidates are pairwise more than q apart
// (Chebyshev), so at most ceil(W/(q+1)) * ceil(H/(q+1)) exist; the host sizes the list so.
#ifndef PIXEL
#define PIXEL uchar
#endif
typedef PIXEL T;

#ifdef PIXEL_IS_FLOAT
typedef float THRESHOLD_T;
#define BITS(r) as_uint(r)
#else
typedef int THRESHOLD_T;
#define BITS(r) ((uint)(r))
#endif

#define CAT(a, b) a##b
#define VEC16(t) CAT(t, 16)
#define LANES 16

// p' of the window beats p: R(p') > R(p), or a tie with p' before p in raster order.
static bool beats(__global const T* R, int width, int xx, int yy, int x, int y, T r) {
  const T v = R[(size_t)yy * width + xx];
  return v > r || (v == r && (yy < y || (yy == y && xx < x)));
}

// The SPEC window test at p = (x, y), R(p) = r > T already known, ring by ring outwards from
// p: a pixel that is not a local maximum nearly always has a higher neighbour close by, so
// the test ends after a few reads (raster order from the window's corner read ~30 per pixel
// above T on a textured sky, rings ~5); a candidate reads the whole window either way.
static bool is_candidate(__global const T* R, int width, int height, int x, int y, T r, int q) {
  for (int d = 1; d <= q; ++d) {
    const int x_lo = max(0, x - d), x_hi = min(width - 1, x + d);
    if (y - d >= 0)
      for (int xx = x_lo; xx <= x_hi; ++xx)
        if (beats(R, width, xx, y - d, x, y, r)) return false;
    if (y + d < height)
      for (int xx = x_lo; xx <= x_hi; ++xx)
        if (beats(R, width, xx, y + d, x, y, r)) return false;
    const int y_lo = max(0, y - d + 1), y_hi = min(height - 1, y + d - 1);
    for (int yy = y_lo; yy <= y_hi; ++yy) {
      if (x - d >= 0 && beats(R, width, x - d, yy, x, y, r)) return false;
      if (x + d < width && beats(R, width, x + d, yy, x, y, r)) return false;
    }
  }
  return true;
}

// One work-item per LANES pixels of a row: on a sky map nearly every pixel is at or below T,
// so one vector load and compare rejects the whole run (a work-item per pixel with an early
// return ran at a third of K1's speed on PoCL); the window test runs only where R > T.
__kernel void select_candidates(__global const T* R, __global const uchar* mask, int has_mask, int width,
                                int height, THRESHOLD_T threshold, int q, __global volatile uint* count,
                                __global uint2* out, uint capacity) {
  const int x0 = get_global_id(0) * LANES;
  const int y = get_global_id(1);
  if (x0 >= width || y >= height) return;
  const size_t row = (size_t)y * width;
  if (x0 + LANES <= width) {
    // Compared in the map's own lanes (16 x int or float is a 512-bit vector, an ABI note
    // on CPUs without AVX-512); an integer T >= the type's maximum rejects every pixel.
#ifdef PIXEL_IS_FLOAT
    const float8 lo = vload8(0, R + row + x0), hi = vload8(0, R + row + x0 + 8);
    if (!any((lo > threshold) | (hi > threshold))) return;
#else
    const VEC16(PIXEL) v = vload16(0, R + row + x0);
    if (threshold >= 0 && !any(v > (PIXEL)min(threshold, (int)(PIXEL)(-1)))) return;
#endif
  }
  const int x_end = min(width, x0 + LANES);
  for (int x = x0; x < x_end; ++x) {
    const size_t i = row + x;
    const T r = R[i];
    if (!(r > threshold) || (has_mask && mask[i] == 0)) continue;
    if (!is_candidate(R, width, height, x, y, r, q)) continue;
    const uint slot = atomic_inc(count);
    if (slot < capacity) out[slot] = (uint2)((uint)i, BITS(r));
  }
}
