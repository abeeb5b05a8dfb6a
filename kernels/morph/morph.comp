// kernels/morph/morph.comp - K1 (SPEC.md): M+ = I - max(O_h, O_v), M- = min(C_h, C_v) - I,
//   O_h(x,y) = max_{|i|<=w} min_{|j|<=w} Ĩ(x+i+j, y)   (C swaps min and max, _v along y).
// Algorithm: each invocation computes a block of RUN consecutive pixels in ROWS rows. Each
// row segment Ĩ(x0-2w .. x0+RUN-1+2w) and each column segment (ROWS + 4w values) is loaded
// once and eroded/dilated in private arrays indexed by constants after unrolling (issue 4:
// 16 pixels per invocation ran ~5x faster than one on lavapipe).
// Storage: images are uint words, rows padded to a multiple of 16 pixels (the host owns
// that layout), so a run of 16 pixels covers whole words for u8 (4/word) and u16 (2/word)
// and no 8-bit storage is needed. u8/u16 values are exact in float, so one code path
// computes every type bit-exactly.
#version 450

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int W = 2;       // half window w
layout(constant_id = 2) const int PIXEL = 0;   // 0 u8, 1 u16, 2 f32

const int RUN = 16;
const int ROWS = 4;  // rows per invocation: the vertical pass reuses each column's loads

layout(std430, set = 0, binding = 0) readonly buffer In { uint src[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Bright { uint bright[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Dark { uint dark[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;   // elements per row, a multiple of RUN
  int runs;     // stride / RUN * ceil(height / ROWS): number of invocations
} pc;

// Ĩ(x, y): every read clamps (the image is padded once, at the summed offset).
float pixel(int x, int y) {
  x = clamp(x, 0, pc.width - 1);
  y = clamp(y, 0, pc.height - 1);
  const uint i = uint(y * pc.stride + x);
  if (PIXEL == 0) return float((src[i >> 2] >> ((i & 3u) * 8u)) & 0xffu);
  if (PIXEL == 1) return float((src[i >> 1] >> ((i & 1u) * 16u)) & 0xffffu);
  return uintBitsToFloat(src[i]);
}

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  if (id >= uint(pc.runs)) return;
  const int runs_per_row = pc.stride / RUN;
  const int y0 = (int(id) / runs_per_row) * ROWS;
  const int x0 = (int(id) % runs_per_row) * RUN;

  // Vertical, per column: ROWS + 4w values once, erosion/dilation over ROWS + 2w windows,
  // then the ROWS openings/closings (a column's loads serve ROWS outputs).
  float open_v[ROWS][RUN], close_v[ROWS][RUN];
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

  for (int r = 0; r < ROWS; ++r) {
    const int y = y0 + r;
    if (y >= pc.height) break;
    // Horizontal: segment, then erosion/dilation (width 2w+1), then their dilation/erosion.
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
    float plus[RUN], minus[RUN];
    for (int k = 0; k < RUN; ++k) {
      float open_h = ero[k], close_h = dil[k];
      for (int t = 1; t <= 2 * W; ++t) {
        open_h = max(open_h, ero[k + t]);
        close_h = min(close_h, dil[k + t]);
      }
      const float I = seg[k + 2 * W];
      // An opening never exceeds I and a closing is never below it: both are >= 0.
      plus[k] = I - max(open_h, open_v[r][k]);
      minus[k] = min(close_h, close_v[r][k]) - I;
    }
    const uint base = uint(y * pc.stride + x0);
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
