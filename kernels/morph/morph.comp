// kernels/morph/morph.comp - K1 (SPEC.md): M+ = I - max(O_h, O_v), M- = min(C_h, C_v) - I,
//   O_h(x,y) = max_{|i|<=w} min_{|j|<=w} Ĩ(x+i+j, y)   (C swaps min and max, _v along y).
// Algorithm: each invocation computes a block of RUN consecutive pixels in ROWS rows. Each
// row segment Ĩ(x0-2w .. x0+RUN-1+2w) and each column segment (ROWS + 4w values) is loaded
// once and eroded/dilated in private arrays: for w <= DIRECT_MAX directly (O(w) per value,
// loops with constant trip counts that unroll to constant indices: issue 4 measured 16
// pixels per invocation ~5x faster than one on lavapipe), above it by van Herk/Gil-Werman
// (block prefix/suffix min and max, O(1) per value).
// Why two algorithms: llvmpipe (lavapipe) ends every loop of an invocation once the
// invocation has run LP_MAX_TGSI_LOOP_ITERATIONS = 65535 loop iterations in total (one
// limiter shared by all loops, gallivm lp_bld_ir_common.c), silently. The direct form runs
// ~64 w^2 iterations per invocation (61.6k at w = 24, 66.2k at w = 25: the maps broke from
// w = 25 on); van Herk runs ~6 (RUN + 4w) per column, ~24k at w = 64.
// Storage: images are uint words, rows padded to a multiple of 16 pixels (the host owns
// that layout), so a run of 16 pixels covers whole words for u8 (4/word) and u16 (2/word)
// and no 8-bit storage is needed. u8/u16 values are exact in float, so one code path
// computes every type bit-exactly (min and max are exact: every schedule gives the same bits).
#version 450

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int W = 2;       // half window w
layout(constant_id = 2) const int PIXEL = 0;   // 0 u8, 1 u16, 2 f32
layout(constant_id = 3) const int DIRECT_MAX = 8;  // largest w eroded directly (host: launch_morph.cpp)

const int RUN = 16;
const int ROWS = 4;  // rows per invocation: the vertical pass reuses each column's loads

layout(std430, set = 0, binding = 0) readonly buffer In { uint src[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Bright { uint bright[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Dark { uint dark[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;   // elements per row, a multiple of RUN
  int runs;     // stride / RUN * ceil(band rows / ROWS): number of invocations
  int y_first;  // the band's first row (a multiple of ROWS; see backends/vulkan/bands.h)
  int in_origin;   // element of (0, 0) in the bound part of In (<= 0)
  int out_origin;  // same for Bright and Dark
} pc;

// Ĩ(x, y): every read clamps (the image is padded once, at the summed offset).
float pixel(int x, int y) {
  x = clamp(x, 0, pc.width - 1);
  y = clamp(y, 0, pc.height - 1);
  const uint i = uint(y * pc.stride + x + pc.in_origin);
  if (PIXEL == 0) return float((src[i >> 2] >> ((i & 3u) * 8u)) & 0xffu);
  if (PIXEL == 1) return float((src[i >> 1] >> ((i & 1u) * 16u)) & 0xffffu);
  return uintBitsToFloat(src[i]);
}

const int K = 2 * W + 1;   // window length
const int L = RUN + 4 * W;  // longest segment (RUN >= ROWS)

// Per invocation: the vertical openings/closings of its block, then one row's horizontal
// ones and the row's own pixels.
float open_v[ROWS][RUN], close_v[ROWS][RUN];
float open_h[RUN], close_h[RUN], centre[RUN];

// ---- direct (w <= DIRECT_MAX)

void columns_direct(int x0, int y0) {
  // Per column: ROWS + 4w values once, erosion/dilation over ROWS + 2w windows, then the
  // ROWS openings/closings (a column's loads serve ROWS outputs).
  for (int k = 0; k < RUN; ++k) {
    float col[ROWS + 4 * W];
    for (int j = 0; j < ROWS + 4 * W; ++j) col[j] = pixel(x0 + k, y0 - 2 * W + j);
    float ero[ROWS + 2 * W], dil[ROWS + 2 * W];
    for (int m = 0; m < ROWS + 2 * W; ++m) {
      float lo = col[m], hi = col[m];
      for (int t = 1; t <= 2 * W; ++t) {
        lo = min(lo, col[m + t]);
        hi = max(hi, col[m + t]);
      }
      ero[m] = lo;
      dil[m] = hi;
    }
    for (int r = 0; r < ROWS; ++r) {
      float o = ero[r], c = dil[r];
      for (int t = 1; t <= 2 * W; ++t) {
        o = max(o, ero[r + t]);
        c = min(c, dil[r + t]);
      }
      open_v[r][k] = o;
      close_v[r][k] = c;
    }
  }
}

void row_direct(int x0, int y) {
  // Segment, then erosion/dilation (width 2w+1), then their dilation/erosion.
  float seg[RUN + 4 * W];
  for (int j = 0; j < RUN + 4 * W; ++j) seg[j] = pixel(x0 - 2 * W + j, y);
  float ero[RUN + 2 * W], dil[RUN + 2 * W];
  for (int m = 0; m < RUN + 2 * W; ++m) {
    float lo = seg[m], hi = seg[m];
    for (int t = 1; t <= 2 * W; ++t) {
      lo = min(lo, seg[m + t]);
      hi = max(hi, seg[m + t]);
    }
    ero[m] = lo;
    dil[m] = hi;
  }
  for (int k = 0; k < RUN; ++k) {
    float o = ero[k], c = dil[k];
    for (int t = 1; t <= 2 * W; ++t) {
      o = max(o, ero[k + t]);
      c = min(c, dil[k + t]);
    }
    open_h[k] = o;
    close_h[k] = c;
    centre[k] = seg[k + 2 * W];
  }
}

// ---- van Herk/Gil-Werman (w > DIRECT_MAX)

// One window pass in place: va[m] <- A(va[m .. m+2w]), vb[m] <- B(vb[m .. m+2w]) for
// m < n - 2w, with (A, B) = (min, max) for the erosion/dilation stage and (max, min) for the
// opening/closing stage. Blocks of K values from index 0: g = prefix within the block,
// running suffix h backwards; a window [m, m+2w] spans at most two blocks, so its result is
// op(h[m], g[m+2w]).
float va[L], vb[L], ga[L], gb[L];

void vhgw(int n, bool second) {
  float a = 0.0, b = 0.0;
  int phase = 0;  // i mod K
  for (int i = 0; i < n; ++i) {
    if (phase == 0) {
      a = va[i];
      b = vb[i];
    } else {
      a = second ? max(a, va[i]) : min(a, va[i]);
      b = second ? min(b, vb[i]) : max(b, vb[i]);
    }
    ga[i] = a;
    gb[i] = b;
    phase = phase == K - 1 ? 0 : phase + 1;
  }
  phase = (n - 1) % K;
  for (int i = n - 1; i >= 0; --i) {
    // A block ends at phase K - 1 and at the segment's last value.
    if (i == n - 1 || phase == K - 1) {
      a = va[i];
      b = vb[i];
    } else {
      a = second ? max(a, va[i]) : min(a, va[i]);
      b = second ? min(b, vb[i]) : max(b, vb[i]);
    }
    if (i + 2 * W < n) {  // va[i] was read above; later steps read only va[< i]
      va[i] = second ? max(a, ga[i + 2 * W]) : min(a, ga[i + 2 * W]);
      vb[i] = second ? min(b, gb[i + 2 * W]) : max(b, gb[i + 2 * W]);
    }
    phase = phase == 0 ? K - 1 : phase - 1;
  }
}

void columns_vhgw(int x0, int y0) {
  for (int k = 0; k < RUN; ++k) {
    for (int j = 0; j < ROWS + 4 * W; ++j) va[j] = vb[j] = pixel(x0 + k, y0 - 2 * W + j);
    vhgw(ROWS + 4 * W, false);
    vhgw(ROWS + 2 * W, true);
    for (int r = 0; r < ROWS; ++r) {
      open_v[r][k] = va[r];
      close_v[r][k] = vb[r];
    }
  }
}

void row_vhgw(int x0, int y) {
  for (int j = 0; j < RUN + 4 * W; ++j) va[j] = vb[j] = pixel(x0 - 2 * W + j, y);
  for (int k = 0; k < RUN; ++k) centre[k] = va[k + 2 * W];
  vhgw(RUN + 4 * W, false);
  vhgw(RUN + 2 * W, true);
  for (int k = 0; k < RUN; ++k) {
    open_h[k] = va[k];
    close_h[k] = vb[k];
  }
}

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  if (id >= uint(pc.runs)) return;
  const int runs_per_row = pc.stride / RUN;
  const int y0 = pc.y_first + (int(id) / runs_per_row) * ROWS;
  const int x0 = (int(id) % runs_per_row) * RUN;

  if (W <= DIRECT_MAX) columns_direct(x0, y0);
  else columns_vhgw(x0, y0);

  for (int r = 0; r < ROWS; ++r) {
    const int y = y0 + r;
    if (y >= pc.height) break;
    if (W <= DIRECT_MAX) row_direct(x0, y);
    else row_vhgw(x0, y);
    float plus[RUN], minus[RUN];
    for (int k = 0; k < RUN; ++k) {
      const float I = centre[k];
      // An opening never exceeds I and a closing is never below it: both are >= 0.
      plus[k] = I - max(open_h[k], open_v[r][k]);
      minus[k] = min(close_h[k], close_v[r][k]) - I;
    }
    const uint base = uint(y * pc.stride + x0 + pc.out_origin);
    if (PIXEL == 0) {
      for (int q = 0; q < RUN / 4; ++q) {
        bright[base / 4 + q] = uint(plus[4 * q]) | (uint(plus[4 * q + 1]) << 8) | (uint(plus[4 * q + 2]) << 16) |
                               (uint(plus[4 * q + 3]) << 24);
        dark[base / 4 + q] = uint(minus[4 * q]) | (uint(minus[4 * q + 1]) << 8) | (uint(minus[4 * q + 2]) << 16) |
                             (uint(minus[4 * q + 3]) << 24);
      }
    } else if (PIXEL == 1) {
      for (int q = 0; q < RUN / 2; ++q) {
        bright[base / 2 + q] = uint(plus[2 * q]) | (uint(plus[2 * q + 1]) << 16);
        dark[base / 2 + q] = uint(minus[2 * q]) | (uint(minus[2 * q + 1]) << 16);
      }
    } else {
      for (int q = 0; q < RUN; ++q) {
        bright[base + q] = floatBitsToUint(plus[q]);
        dark[base + q] = floatBitsToUint(minus[q]);
      }
    }
  }
}
