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
// and no 8-bit storage is needed. They are read and written as uvec4: a run is 1 (u8),
// 2 (u16) or 4 (f32) whole, aligned uvec4 (buffers are bound whole). The
// direct form loads each row of its block once as uvec4 and takes the columns from those
// registers: llvmpipe runs every storage-buffer access as a loop over the SIMD lanes with
// a scalar load per lane (one loop for the components of a vector access), so per-pixel
// scalar reads cost ~10x these (backends/vulkan/README.md, "Why lavapipe is slower than
// PoCL"). Padding columns (x >= width) are read raw and written as 0. u8/u16 values are exact in float, so one code path
// computes every type bit-exactly (min and max are exact: every schedule gives the same bits).
#version 450
#extension GL_EXT_control_flow_attributes : require

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int W = 2;       // half window w
layout(constant_id = 2) const int PIXEL = 0;   // 0 u8, 1 u16, 2 f32
layout(constant_id = 3) const int DIRECT_MAX = 8;  // largest w eroded directly (host: backends/vulkan/morph.cpp)

const int RUN = 16;
const int ROWS = 4;  // rows per invocation: the vertical pass reuses each column's loads

layout(std430, set = 0, binding = 0) readonly buffer In { uvec4 src[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Bright { uvec4 bright[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Dark { uvec4 dark[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;   // elements per row, a multiple of RUN
  int runs;     // stride / RUN * ceil(height / ROWS): number of invocations
} pc;

const int PPW = PIXEL == 0 ? 4 : (PIXEL == 1 ? 2 : 1);  // pixels per word
const int PPV = 4 * PPW;                                 // pixels per uvec4
const int VR = RUN / PPV;                                // uvec4 per run

uint word(uint w) { return src[w >> 2u][w & 3u]; }

// Ĩ(x, y): every read clamps (the image is padded once, at the summed offset).
float pixel(int x, int y) {
  x = clamp(x, 0, pc.width - 1);
  y = clamp(y, 0, pc.height - 1);
  const uint i = uint(y * pc.stride + x);
  if (PIXEL == 0) return float((word(i >> 2) >> ((i & 3u) * 8u)) & 0xffu);
  if (PIXEL == 1) return float((word(i >> 1) >> ((i & 1u) * 16u)) & 0xffffu);
  return uintBitsToFloat(word(i));
}

// Pixel p (0 .. PPW - 1) of a word.
float unpack_word(uint w, int p) {
  if (PIXEL == 0) return float((w >> (8 * p)) & 0xffu);
  if (PIXEL == 1) return float((w >> (16 * p)) & 0xffffu);
  return uintBitsToFloat(w);
}

// Pixel k (0 .. PPV - 1, a constant after unrolling) of a uvec4.
float unpack(uvec4 q, int k) {
  if (PIXEL == 0) return float((q[k >> 2] >> (8 * (k & 3))) & 0xffu);
  if (PIXEL == 1) return float((q[k >> 1] >> (16 * (k & 1))) & 0xffffu);
  return uintBitsToFloat(q[k]);
}

const int K = 2 * W + 1;   // window length
const int L = RUN + 4 * W;  // longest segment (RUN >= ROWS)

// Per invocation: the vertical openings/closings of its block, then one row's horizontal
// ones and the row's own pixels.
float open_v[ROWS][RUN], close_v[ROWS][RUN];
float open_h[RUN], close_h[RUN], centre[RUN];

// ---- direct (w <= DIRECT_MAX)

const int WD = W <= DIRECT_MAX ? W : 1;  // sizes the direct form's arrays (unused above)
const int SB = (2 * WD + PPV - 1) / PPV;  // uvec4 either side of a run for a row's 2w halo
const int SW = (2 * WD + PPW - 1) / PPW;  // the same in words (read as words when < 4)
const int LEFT_N = SW < 4 ? SW * PPW : SB * PPV;  // left halo pixels held, ending at x0 - 1
// Columns from the block's rows in registers for w <= REG_MAX; wider direct windows read
// each column pixel by pixel (ROWS + 4w rows x RUN in registers made lavapipe's LLVM take
// ~10 s per pipeline at w = 8: CI and first calls pay that).
const int REG_MAX = 4;
const int WR = W <= REG_MAX ? W : 1;
// The block's rows y0 - 2w .. y0 + ROWS + 2w - 1 (clamped), RUN raw pixels each, for the
// column pass; the 2w pixels left and right of the run (SB uvec4, the last / first 2w used)
// of the row being filtered.
float rows_v[ROWS + 4 * WR][RUN];
float left_v[SB * PPV], right_v[SB * PPV];

void load_rows(int x0, int y0) {
  [[unroll]] for (int j = 0; j < ROWS + 4 * WR; ++j) {
    const int y = clamp(y0 - 2 * W + j, 0, pc.height - 1);
    const uint v0 = uint(y * pc.stride + x0) / uint(PPV);
    [[unroll]] for (int b = 0; b < VR; ++b) {
      const uvec4 q = src[v0 + uint(b)];
      [[unroll]] for (int k = 0; k < PPV; ++k) rows_v[j][b * PPV + k] = unpack(q, k);
    }
  }
}

void columns_direct(int x0, int y0) {
  // Per column: ROWS + 4w values (from rows_v), erosion/dilation over ROWS + 2w windows,
  // then the ROWS openings/closings.
  for (int k = 0; k < RUN; ++k) {
    float col[ROWS + 4 * W];
    for (int j = 0; j < ROWS + 4 * W; ++j) col[j] = W <= REG_MAX ? rows_v[j][k] : pixel(x0 + k, y0 - 2 * W + j);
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

void row_direct(int x0, int r, int y) {
  // Segment Ĩ(x0 - 2w .. x0 + RUN - 1 + 2w, y): the run (from rows_v for w <= REG_MAX, where
  // the caller unrolls the rows so r is a constant; else read again), the halo either side
  // (SW words, or SB uvec4 where the halo is 4 words or more), x clamped to the image (left:
  // only at x0 = 0, where pixel 0 is the run's first; right: Ĩ(width - 1, y), read where the
  // segment passes the image).
  const uint v0 = uint(y * pc.stride + x0) / uint(PPV);
  float run_v[RUN];
  if (W <= REG_MAX) {
    [[unroll]] for (int k = 0; k < RUN; ++k) run_v[k] = rows_v[2 * WR + r][k];
  } else {
    [[unroll]] for (int b = 0; b < VR; ++b) {
      const uvec4 q = src[v0 + uint(b)];
      [[unroll]] for (int k = 0; k < PPV; ++k) run_v[b * PPV + k] = unpack(q, k);
    }
  }
  if (x0 > 0) {
    if (SW < 4) {
      [[unroll]] for (int s = 0; s < SW; ++s) {
        const uint w = word(4u * v0 - uint(SW - s));
        [[unroll]] for (int p = 0; p < PPW; ++p) left_v[s * PPW + p] = unpack_word(w, p);
      }
    } else {
      [[unroll]] for (int b = 0; b < SB; ++b) {
        const uvec4 q = src[v0 - uint(SB - b)];
        [[unroll]] for (int k = 0; k < PPV; ++k) left_v[b * PPV + k] = unpack(q, k);
      }
    }
  }
  if (x0 + RUN < pc.width) {
    if (SW < 4) {
      [[unroll]] for (int s = 0; s < SW; ++s) {
        const uint w = word(4u * (v0 + uint(VR)) + uint(s));
        [[unroll]] for (int p = 0; p < PPW; ++p) right_v[s * PPW + p] = unpack_word(w, p);
      }
    } else {
      [[unroll]] for (int b = 0; b < SB; ++b) {
        const uvec4 q = src[v0 + uint(VR + b)];
        [[unroll]] for (int k = 0; k < PPV; ++k) right_v[b * PPV + k] = unpack(q, k);
      }
    }
  }
  const float last = x0 + RUN + 2 * W > pc.width ? pixel(pc.width - 1, y) : 0.0;
  float seg[RUN + 4 * W];
  for (int j = 0; j < RUN + 4 * W; ++j) {
    const int x = x0 - 2 * W + j;
    float raw;
    if (j < 2 * W) raw = x0 > 0 ? left_v[LEFT_N - 2 * W + j] : run_v[0];
    else if (j < 2 * W + RUN) raw = run_v[j - 2 * W];
    else raw = right_v[j - 2 * W - RUN];
    seg[j] = x >= pc.width ? last : raw;
  }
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

// Output row r (y = y0 + r) of the block: its horizontal pass, then M+ and M-.
void output_row(int x0, int r, int y) {
  if (W <= DIRECT_MAX) row_direct(x0, r, y);
  else row_vhgw(x0, y);
  float plus[RUN], minus[RUN];
  for (int k = 0; k < RUN; ++k) {
    const float I = centre[k];
    // An opening never exceeds I and a closing is never below it: both are >= 0.
    // Padding columns (raw values there) are written as 0.
    const bool inside = x0 + k < pc.width;
    plus[k] = inside ? I - max(open_h[k], open_v[r][k]) : 0.0;
    minus[k] = inside ? min(close_h[k], close_v[r][k]) - I : 0.0;
  }
  const uint v0 = uint(y * pc.stride + x0) / uint(PPV);
  [[unroll]] for (int b = 0; b < VR; ++b) {
    uvec4 pb = uvec4(0u), db = uvec4(0u);
    [[unroll]] for (int c = 0; c < 4; ++c)
      [[unroll]] for (int p = 0; p < PPW; ++p) {
        const int k = (b * 4 + c) * PPW + p;
        if (PIXEL == 2) {
          pb[c] = floatBitsToUint(plus[k]);
          db[c] = floatBitsToUint(minus[k]);
        } else {
          pb[c] |= uint(plus[k]) << (32 / PPW * p);
          db[c] |= uint(minus[k]) << (32 / PPW * p);
        }
      }
    bright[v0 + uint(b)] = pb;
    dark[v0 + uint(b)] = db;
  }
}

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  if (id >= uint(pc.runs)) return;
  const int runs_per_row = pc.stride / RUN;
  const int y0 = (int(id) / runs_per_row) * ROWS;
  const int x0 = (int(id) % runs_per_row) * RUN;

  if (W <= DIRECT_MAX) {
    if (W <= REG_MAX) load_rows(x0, y0);
    columns_direct(x0, y0);
  } else {
    columns_vhgw(x0, y0);
  }

  // For w <= REG_MAX the rows are unrolled (r indexes rows_v, open_v, close_v with
  // constants: registers, not lavapipe's per-lane scratch loops); wider windows keep a loop
  // (their unrolled shader took lavapipe's LLVM ~10 s to compile).
  if (W <= REG_MAX) {
    [[unroll]] for (int r = 0; r < ROWS; ++r)
      if (y0 + r < pc.height) output_row(x0, r, y0 + r);
  } else {
    for (int r = 0; r < ROWS; ++r) {
      if (y0 + r >= pc.height) break;
      output_row(x0, r, y0 + r);
    }
  }
}
