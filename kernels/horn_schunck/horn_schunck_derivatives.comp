// kernels/horn_schunck/horn_schunck_derivatives.comp - K4 (SPEC.md): Ix, Iy, It of Horn &
// Schunck over the 2x2x2 cube of E1 = f(I1), E2 = f(I2), every read replicate-clamped.
// Computed once per call; the iteration kernels read them. float32 throughout.
// Schedule: a run of 16 pixels of a row per invocation, read as uvec4 (1, 2 or 4 per row for
// u8, u16, f32) plus the pixel after the run, written as vec4: llvmpipe runs every
// storage-buffer access as a per-lane loop, so per-pixel scalar reads (8 per pixel) cost
// several times these (backends/vulkan/README.md). Padding columns are written as 0.
#version 450
#extension GL_EXT_control_flow_attributes : require

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int PIXEL = 0;  // 0 u8, 1 u16, 2 f32

layout(std430, set = 0, binding = 0) readonly buffer I1 { uvec4 i1[]; };
layout(std430, set = 0, binding = 1) readonly buffer I2 { uvec4 i2[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Ix { vec4 ix[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Iy { vec4 iy[]; };
layout(std430, set = 0, binding = 4) writeonly buffer It { vec4 it[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;
} pc;

const int RUN = 16;
const int PPW = PIXEL == 0 ? 4 : (PIXEL == 1 ? 2 : 1);  // pixels per word
const int PPV = 4 * PPW;                                 // pixels per uvec4
const int VR = RUN / PPV;                                // uvec4 per run

// f(I): u8 / 255, u16 / 65535, f32 as given; `k` (a constant after unrolling) picks the
// pixel of q.
float unpack(uvec4 q, int k) {
  if (PIXEL == 0) return float((q[k >> 2] >> (8 * (k & 3))) & 0xffu) / 255.0;
  if (PIXEL == 1) return float((q[k >> 1] >> (16 * (k & 1))) & 0xffffu) / 65535.0;
  return uintBitsToFloat(q[k]);
}
// The pixel at element i (x, y already clamped), from the uvec4 that holds it.
float single(uvec4 q, uint i) {
  const uint w = i / uint(PPW), c = w & 3u;
  if (PIXEL == 0) return float((q[c] >> ((i & 3u) * 8u)) & 0xffu) / 255.0;
  if (PIXEL == 1) return float((q[c] >> ((i & 1u) * 16u)) & 0xffffu) / 65535.0;
  return uintBitsToFloat(q[c]);
}

// E1, E2 of rows y (0) and y + 1 (1, clamped), pixels x0 .. x0 + 16 (the last where x0 + 16
// is in the image).
float a[2][RUN + 1], b[2][RUN + 1];

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  const int runs = pc.stride / RUN;
  if (id >= uint(runs) * uint(pc.height)) return;
  const int y = int(id) / runs;
  const int x0 = (int(id) - y * runs) * RUN;
  const bool has_next = x0 + RUN < pc.width;
  [[unroll]] for (int r = 0; r < 2; ++r) {
    const uint base = uint(min(y + r, pc.height - 1) * pc.stride + x0);
    [[unroll]] for (int v = 0; v < VR; ++v) {
      const uvec4 q1 = i1[base / uint(PPV) + uint(v)], q2 = i2[base / uint(PPV) + uint(v)];
      [[unroll]] for (int k = 0; k < PPV; ++k) {
        a[r][v * PPV + k] = unpack(q1, k);
        b[r][v * PPV + k] = unpack(q2, k);
      }
    }
    a[r][RUN] = 0.0;
    b[r][RUN] = 0.0;
    if (has_next) {
      const uint i = base + uint(RUN);
      a[r][RUN] = single(i1[i / uint(PPV)], i);
      b[r][RUN] = single(i2[i / uint(PPV)], i);
    }
  }
  const uint o = uint(y * pc.stride + x0) / 4u;
  [[unroll]] for (int v = 0; v < RUN / 4; ++v) {
    vec4 gx, gy, gt;
    [[unroll]] for (int c = 0; c < 4; ++c) {
      const int k = 4 * v + c;
      // x + 1 clamps to x at the last column; padding columns (x >= width) are written 0.
      const bool next_in = x0 + k + 1 < pc.width;
      const float a00 = a[0][k], a01 = a[1][k], b00 = b[0][k], b01 = b[1][k];
      const float a10 = next_in ? a[0][k + 1] : a00, a11 = next_in ? a[1][k + 1] : a01;
      const float b10 = next_in ? b[0][k + 1] : b00, b11 = next_in ? b[1][k + 1] : b01;
      const bool inside = x0 + k < pc.width;
      gx[c] = inside ? 0.25 * ((a10 - a00) + (a11 - a01) + (b10 - b00) + (b11 - b01)) : 0.0;
      gy[c] = inside ? 0.25 * ((a01 - a00) + (a11 - a10) + (b01 - b00) + (b11 - b10)) : 0.0;
      gt[c] = inside ? 0.25 * ((b00 - a00) + (b10 - a10) + (b01 - a01) + (b11 - a11)) : 0.0;
    }
    ix[o + uint(v)] = gx;
    iy[o + uint(v)] = gy;
    it[o + uint(v)] = gt;
  }
}
