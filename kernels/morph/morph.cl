// kernels/morph/morph.cl - K1 (SPEC.md): M+ = I - max(O_h, O_v), M- = min(C_h, C_v) - I with
// 1-D line openings/closings of window 2W+1; every read goes through the replicate border at
// the summed offset (the image is padded once, intermediates are never clamped).
//
// OpenCL C 1.2, no extensions. Build options:
//   -DPIXEL=uchar|ushort|float   pixel type of input and both maps
//   -DW=<w>                      half window (1..64), so every loop below has fixed bounds
//   -DROWS=<n>                   output rows per work-item (schedule, chosen by the host)
//   -DTILE_W=<x> -DTILE_H=<y>    also build morph_local, the local-memory tile (work-group size)
//   -DVEC_T=<T>16                also build morph_vec, 16 pixels per work-item as one vector
//
// Algorithm: min/max are exact in every type, so the result is bit-exact whatever the order
// of evaluation. Schedule: one work-item owns one column x and ROWS consecutive rows. The
// vertical filters slide a register window of ROWS + 4W column values down the rows (each
// input read once per work-item instead of (2W+1)^2 times); the horizontal filters read the
// 4W+1 row neighbours and take the 2W+1 window minima with the van Herk split at the centre
// (every window contains the centre value, so window i = min(suffix-min left, prefix-min right)).
// Neighbouring work-items are neighbouring columns, so PoCL's work-group vectoriser turns the
// row reads into contiguous vector loads.
#ifndef PIXEL
#define PIXEL uchar
#endif
#ifndef W
#define W 2
#endif
#ifndef ROWS
#define ROWS 16
#endif

typedef PIXEL T;

// std::min / std::max semantics (keep the first argument on ties), as the reference.
#define MINV(a, b) ((b) < (a) ? (b) : (a))
#define MAXV(a, b) ((a) < (b) ? (b) : (a))

#define SPAN (4 * W + 1)

// Opening and closing at the centre of a line of SPAN values: max_i min_j and min_i max_j of
// a[2W+i+j] over |i|,|j| <= W. One definition for scalars and for 16-lane vectors (the
// vector path), so both compute the same thing in the same order.
// van Herk: lo_l[i] = min a[i..2W], lo_r[i] = min a[2W..2W+i]; window i = a[i..i+2W].
#define DEFINE_LINE_OPEN_CLOSE(NAME, TYPE, MIN, MAX)          \
  inline void NAME(const TYPE* a, TYPE* open, TYPE* close) { \
    TYPE lo_l[2 * W + 1], hi_l[2 * W + 1];                    \
    lo_l[2 * W] = a[2 * W];                                   \
    hi_l[2 * W] = a[2 * W];                                   \
    _Pragma("unroll") for (int i = 2 * W - 1; i >= 0; --i) {  \
      lo_l[i] = MIN(lo_l[i + 1], a[i]);                       \
      hi_l[i] = MAX(hi_l[i + 1], a[i]);                       \
    }                                                         \
    TYPE lo_r = a[2 * W], hi_r = a[2 * W];                    \
    TYPE o = MIN(lo_l[0], lo_r), c = MAX(hi_l[0], hi_r);      \
    _Pragma("unroll") for (int i = 1; i <= 2 * W; ++i) {      \
      lo_r = MIN(lo_r, a[2 * W + i]);                         \
      hi_r = MAX(hi_r, a[2 * W + i]);                         \
      o = MAX(o, MIN(lo_l[i], lo_r));                         \
      c = MIN(c, MAX(hi_l[i], hi_r));                         \
    }                                                         \
    *open = o;                                                \
    *close = c;                                               \
  }
DEFINE_LINE_OPEN_CLOSE(line_open_close, T, MINV, MAXV)

// Vertical opening and closing at rows 2W .. 2W + ROWS - 1 of a column window of
// ROWS + 4W values: the erosions/dilations of window 2W+1 are computed once per row of the
// window (each shared by 2W+1 outputs), then their maxima/minima. Scalars and 16-lane vectors.
#define DEFINE_COLUMN_OPEN_CLOSE(NAME, TYPE, MIN, MAX)                 \
  inline void NAME(const TYPE* col, TYPE* open, TYPE* close) {         \
    TYPE ero[ROWS + 2 * W], dil[ROWS + 2 * W];                         \
    _Pragma("unroll") for (int m = 0; m < ROWS + 2 * W; ++m) {         \
      TYPE lo = col[m], hi = col[m];                                   \
      _Pragma("unroll") for (int j = 1; j <= 2 * W; ++j) {             \
        lo = MIN(lo, col[m + j]);                                      \
        hi = MAX(hi, col[m + j]);                                      \
      }                                                                \
      ero[m] = lo;                                                     \
      dil[m] = hi;                                                     \
    }                                                                  \
    _Pragma("unroll") for (int r = 0; r < ROWS; ++r) {                 \
      TYPE o = ero[r], c = dil[r];                                     \
      _Pragma("unroll") for (int i = 1; i <= 2 * W; ++i) {             \
        o = MAX(o, ero[r + i]);                                        \
        c = MIN(c, dil[r + i]);                                        \
      }                                                                \
      open[r] = o;                                                     \
      close[r] = c;                                                    \
    }                                                                  \
  }
DEFINE_COLUMN_OPEN_CLOSE(column_open_close, T, MINV, MAXV)

// Horizontal opening and closing at column x of one row, reads clamped to [0, width-1].
inline void line_h(__global const T* row, int x, int width, int interior, T* open, T* close) {
  T a[SPAN];
  // Interior work-groups read without clamping: consecutive work-items then load consecutive
  // addresses, which the CPU vectoriser turns into vector loads instead of gathers.
  if (interior)
    #pragma unroll
    for (int k = 0; k < SPAN; ++k) a[k] = row[x - 2 * W + k];
  else
    #pragma unroll
    for (int k = 0; k < SPAN; ++k) a[k] = row[clamp(x - 2 * W + k, 0, width - 1)];
  line_open_close(a, open, close);
}

__kernel void morph(__global const T* in, __global T* bright, __global T* dark, int width, int height) {
  const int x = get_global_id(0);
  const int y0 = get_global_id(1) * ROWS;
  // Uniform per work-group: does its whole x range, with the 2W halo, lie inside the row?
  const int gx0 = get_group_id(0) * get_local_size(0);
  const int interior = gx0 >= 2 * W && gx0 + (int)get_local_size(0) + 2 * W <= width;
  if (x >= width || y0 >= height) return;

  // Column window: col[k] = I~(x, y0 - 2W + k).
  T col[ROWS + 4 * W];
  #pragma unroll
  for (int k = 0; k < ROWS + 4 * W; ++k) col[k] = in[(size_t)clamp(y0 - 2 * W + k, 0, height - 1) * width + x];
  T ov[ROWS], cv[ROWS];
  column_open_close(col, ov, cv);
  #pragma unroll
  for (int r = 0; r < ROWS; ++r) {
    const int y = y0 + r;
    if (y >= height) break;
    T oh, ch;
    line_h(in + (size_t)y * width, x, width, interior, &oh, &ch);
    const T I = col[r + 2 * W];
    const size_t o = (size_t)y * width + x;
    // An opening never exceeds I and a closing is never below it: both differences are >= 0.
    bright[o] = (T)(I - MAXV(oh, ov[r]));
    dark[o] = (T)(MINV(ch, cv[r]) - I);
  }
}

#ifdef TILE_W
// Local-memory tile (GPUs, accelerators; -DTILE_W=.. -DTILE_H=.., the work-group size): the
// group loads its tile's rows with a 2W halo left and right and its columns with a 2W halo
// above and below (the cross the two line filters read, clamped once at the image border),
// then each work-item filters one pixel from local memory. Each input pixel is read from
// global memory about (1 + 4W/TILE_W + 4W/TILE_H) times instead of 2 (4W + 1) times.
#define HROW (TILE_W + 4 * W)
__kernel void morph_local(__global const T* in, __global T* bright, __global T* dark, int width, int height) {
  __local T hrow[TILE_H * HROW];
  __local T vcol[(TILE_H + 4 * W) * TILE_W];
  const int lx = get_local_id(0), ly = get_local_id(1);
  const int gx0 = get_group_id(0) * TILE_W, gy0 = get_group_id(1) * TILE_H;
  const int lid = ly * TILE_W + lx;
  for (int i = lid; i < TILE_H * HROW; i += TILE_W * TILE_H) {
    const int r = i / HROW, c = i - r * HROW;
    hrow[i] = in[(size_t)clamp(gy0 + r, 0, height - 1) * width + clamp(gx0 - 2 * W + c, 0, width - 1)];
  }
  for (int i = lid; i < (TILE_H + 4 * W) * TILE_W; i += TILE_W * TILE_H) {
    const int r = i / TILE_W, c = i - r * TILE_W;
    vcol[i] = in[(size_t)clamp(gy0 - 2 * W + r, 0, height - 1) * width + clamp(gx0 + c, 0, width - 1)];
  }
  barrier(CLK_LOCAL_MEM_FENCE);
  const int x = gx0 + lx, y = gy0 + ly;
  if (x >= width || y >= height) return;  // after the barrier: every work-item loads
  T a[SPAN], oh, ch, ov, cv;
  #pragma unroll
  for (int k = 0; k < SPAN; ++k) a[k] = hrow[ly * HROW + lx + k];
  line_open_close(a, &oh, &ch);
  #pragma unroll
  for (int k = 0; k < SPAN; ++k) a[k] = vcol[(ly + k) * TILE_W + lx];
  line_open_close(a, &ov, &cv);
  const T I = a[2 * W];
  const size_t o = (size_t)y * width + x;
  bright[o] = (T)(I - MAXV(oh, ov));
  dark[o] = (T)(MINV(ch, cv) - I);
}
#endif

#ifdef VEC_T
// Vector path (CPU devices: -DVEC_T=uchar16|ushort16|float16): one work-item owns 16
// consecutive pixels of ROWS rows and computes them as one 16-lane vector, so the SIMD width
// does not depend on the driver's work-group vectoriser. Rows of vectors: the vertical filters
// slide a register window down the rows as the scalar path; the horizontal filters load the
// row at 4W + 1 shifted offsets. Vectors that reach past the image (first and last vectors
// of a row) gather their lanes through the clamp; a partial last vector stores only its lanes.
// select() keeps the first argument on ties, as MINV / MAXV.
#define MINW(a, b) select((a), (b), (b) < (a))
#define MAXW(a, b) select((a), (b), (a) < (b))
DEFINE_LINE_OPEN_CLOSE(line_open_close_v, VEC_T, MINW, MAXW)
DEFINE_COLUMN_OPEN_CLOSE(column_open_close_v, VEC_T, MINW, MAXW)

inline VEC_T load_lanes(__global const T* row, int x, int width, int plain) {
  if (plain) return vload16(0, row + x);
  T t[16];
  #pragma unroll
  for (int i = 0; i < 16; ++i) t[i] = row[clamp(x + i, 0, width - 1)];
  return vload16(0, t);
}

inline void store_lanes(VEC_T v, __global T* row, int x, int width) {
  if (x + 16 <= width) {
    vstore16(v, 0, row + x);
    return;
  }
  T t[16];
  vstore16(v, 0, t);
  for (int i = 0; x + i < width; ++i) row[x + i] = t[i];
}

__kernel void morph_vec(__global const T* in, __global T* bright, __global T* dark, int width, int height) {
  const int x0 = get_global_id(0) * 16;
  const int y0 = get_global_id(1) * ROWS;
  if (x0 >= width || y0 >= height) return;
  const int centre_plain = x0 + 16 <= width;
  const int shifted_plain = x0 >= 2 * W && x0 + 16 + 2 * W <= width;
  VEC_T col[ROWS + 4 * W];
  #pragma unroll
  for (int k = 0; k < ROWS + 4 * W; ++k)
    col[k] = load_lanes(in + (size_t)clamp(y0 - 2 * W + k, 0, height - 1) * width, x0, width, centre_plain);
  VEC_T ov[ROWS], cv[ROWS];
  column_open_close_v(col, ov, cv);
  #pragma unroll
  for (int r = 0; r < ROWS; ++r) {
    const int y = y0 + r;
    if (y >= height) break;
    __global const T* row = in + (size_t)y * width;
    VEC_T a[SPAN], oh, ch;
    #pragma unroll
    for (int k = 0; k < SPAN; ++k) a[k] = load_lanes(row, x0 - 2 * W + k, width, shifted_plain);
    line_open_close_v(a, &oh, &ch);
    const VEC_T I = col[r + 2 * W];
    store_lanes(I - MAXW(oh, ov[r]), bright + (size_t)y * width, x0, width);
    store_lanes(MINW(ch, cv[r]) - I, dark + (size_t)y * width, x0, width);
  }
}
#endif
