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

__kernel void select_candidates(__global const T* R, __global const uchar* mask, int has_mask, int width,
                                int height, THRESHOLD_T threshold, int q, __global volatile uint* count,
                                __global uint2* out, uint capacity) {
  const int x = get_global_id(0);
  const int y = get_global_id(1);
  if (x >= width || y >= height) return;
  const size_t i = (size_t)y * width + x;
  if (has_mask && mask[i] == 0) return;
  const T r = R[i];
  if (!(r > threshold)) return;
  const int y_lo = max(0, y - q), y_hi = min(height - 1, y + q);
  const int x_lo = max(0, x - q), x_hi = min(width - 1, x + q);
  // Rows before p: a tie loses to an earlier p', so p needs R(p') < R(p) there.
  for (int yy = y_lo; yy < y; ++yy)
    for (int xx = x_lo; xx <= x_hi; ++xx)
      if (!(R[(size_t)yy * width + xx] < r)) return;
  // p's own row: earlier columns need <, later ones <=.
  for (int xx = x_lo; xx < x; ++xx)
    if (!(R[(size_t)y * width + xx] < r)) return;
  for (int xx = x + 1; xx <= x_hi; ++xx)
    if (R[(size_t)y * width + xx] > r) return;
  // Rows after p: ties are fine (p' comes after p).
  for (int yy = y + 1; yy <= y_hi; ++yy)
    for (int xx = x_lo; xx <= x_hi; ++xx)
      if (R[(size_t)yy * width + xx] > r) return;
  const uint slot = atomic_inc(count);
  if (slot < capacity) out[slot] = (uint2)((uint)i, BITS(r));
}
