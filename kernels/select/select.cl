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

// The per-pixel test of one row run [x0, x0 + LANES) (clipped to the image), ring by ring.
static void select_run(__global const T* R, __global const uchar* mask, int has_mask, int width, int height,
                       THRESHOLD_T threshold, int q, int x0, int y, __global volatile uint* count,
                       __global uint2* out, uint capacity) {
  const size_t row = (size_t)y * width;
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

// Running maxima for dense maps (a textured sky: a fifth of the pixels above T, and one in ten
// of those the highest of its 3x3 neighbours, so the per-pixel window test read most of the
// window for a tenth of the frame). A work-item walks LANES columns down BLOCK_ROWS rows, and
// for each row computes in LANES-wide vectors the maxima of its left part (x-q .. x-1), of the
// whole row of the window (x-q .. x+q) and of its right part (x+1 .. x+q), keeping them for the
// block's rows and their q-row halos (no ring: an index modulo 2q + 1 per tap cost more than
// the taps); row y is decided when row y + q has been read:
//   before = max(left(y), whole(y-q .. y-1)) < R        after = max(right(y), whole(y+1 .. y+q)) <= R.
// Rows outside the image read a value below every pixel that passes T: -inf for f32, 0 for
// integer maps when T >= 0 (so R >= 1). Columns outside, q > QMAX and integer T < 0 take the
// per-pixel test (select_run).
#define BLOCK_ROWS 64
#define QMAX 16
#ifdef PIXEL_IS_FLOAT
#define BELOW_ALL (-INFINITY)
#else
#define BELOW_ALL 0
#endif
typedef VEC16(PIXEL) TV;

// One work-item per LANES columns and BLOCK_ROWS rows. On a sky map nearly every pixel is at
// or below T, so one vector load and compare a row rejects the whole block (a work-item per
// pixel with an early return ran at a third of K1's speed on PoCL).
__kernel void select_candidates(__global const T* R, __global const uchar* mask, int has_mask, int width,
                                int height, THRESHOLD_T threshold, int q, __global volatile uint* count,
                                __global uint2* out, uint capacity) {
  const int x0 = get_global_id(0) * LANES;
  const int y0 = get_global_id(1) * BLOCK_ROWS;
  if (x0 >= width || y0 >= height) return;
  const int y1 = min(height, y0 + BLOCK_ROWS);
  bool any_above = x0 + LANES > width;  // a partial run: tested per pixel
  for (int y = y0; y < y1 && !any_above; ++y) {
    // Compared in the map's own lanes; an integer T >= the type's maximum rejects every pixel.
#ifdef PIXEL_IS_FLOAT
    const float8 lo = vload8(0, R + (size_t)y * width + x0), hi = vload8(0, R + (size_t)y * width + x0 + 8);
    any_above = any((lo > threshold) | (hi > threshold));
#else
    any_above = threshold < 0 || any(vload16(0, R + (size_t)y * width + x0) > (PIXEL)min(threshold, (int)(PIXEL)(-1)));
#endif
  }
  if (!any_above) return;
#ifdef PIXEL_IS_FLOAT
  const bool running = q <= QMAX && x0 >= q && x0 + LANES + q <= width;
#else
  const bool running = q <= QMAX && threshold >= 0 && x0 >= q && x0 + LANES + q <= width;
#endif
  if (!running) {
    for (int y = y0; y < y1; ++y) select_run(R, mask, has_mask, width, height, threshold, q, x0, y, count, out, capacity);
    return;
  }
  TV whole[BLOCK_ROWS + 2 * QMAX], left[BLOCK_ROWS + 2 * QMAX], right[BLOCK_ROWS + 2 * QMAX];
  for (int yy = y0 - q; yy < y1 + q; ++yy) {
    const int slot = yy - (y0 - q);
    TV l = (TV)(BELOW_ALL), r = (TV)(BELOW_ALL), c = (TV)(BELOW_ALL);
    if (yy >= 0 && yy < height) {
      __global const T* p = R + (size_t)yy * width + x0;
      c = vload16(0, p);
      for (int d = 1; d <= q; ++d) {
        l = max(l, vload16(0, p - d));
        r = max(r, vload16(0, p + d));
      }
    }
    whole[slot] = max(max(l, r), c);
    left[slot] = l;
    right[slot] = r;
    const int y = yy - q;  // the row decided now
    if (y < y0) continue;
    const int mid = slot - q;
    TV before = left[mid], after = right[mid];
    for (int d = 1; d <= q; ++d) {
      before = max(before, whole[mid - d]);
      after = max(after, whole[mid + d]);
    }
    const size_t row = (size_t)y * width + x0;
    const TV centre = vload16(0, R + row);
    // Candidates are rare: the lanes are read one by one only where some lane passed.
    const TV thr = (TV)((PIXEL)threshold);  // T >= 0 here for integer maps, below the maximum
    if (!any((centre > thr) & (before < centre) & (after <= centre))) continue;
    uchar pass[LANES];
    T value[LANES];
    vstore16(convert_uchar16(-((centre > thr) & (before < centre) & (after <= centre))), 0, pass);
    vstore16(centre, 0, value);
    for (int i = 0; i < LANES; ++i) {
      if (!pass[i] || (has_mask && mask[row + i] == 0)) continue;
      const uint s = atomic_inc(count);
      if (s < capacity) out[s] = (uint2)((uint)(row + i), BITS(value[i]));
    }
  }
}
