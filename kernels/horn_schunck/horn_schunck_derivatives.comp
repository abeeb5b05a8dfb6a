// kernels/horn_schunck/horn_schunck_derivatives.comp - K4 (SPEC.md): Ix, Iy, It of Horn &
// Schunck over the 2x2x2 cube of E1 = f(I1), E2 = f(I2), every read replicate-clamped.
// Computed once per call; the iteration kernels read them. float32 throughout.
#version 450

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int PIXEL = 0;  // 0 u8, 1 u16, 2 f32

layout(std430, set = 0, binding = 0) readonly buffer I1 { uint i1[]; };
layout(std430, set = 0, binding = 1) readonly buffer I2 { uint i2[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Ix { float ix[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Iy { float iy[]; };
layout(std430, set = 0, binding = 4) writeonly buffer It { float it[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;
  int y_first;     // the band of rows this dispatch writes (backends/vulkan/bands.h)
  int rows;
  int in_origin;   // element of (0, 0) in the bound parts of I1, I2 (<= 0)
  int out_origin;  // same for Ix, Iy, It
} pc;

// f(I) through the replicate boundary: u8 / 255, u16 / 65535, f32 as given.
float e1(int x, int y) {
  const uint i = uint(clamp(y, 0, pc.height - 1) * pc.stride + clamp(x, 0, pc.width - 1) + pc.in_origin);
  if (PIXEL == 0) return float((i1[i >> 2] >> ((i & 3u) * 8u)) & 0xffu) / 255.0;
  if (PIXEL == 1) return float((i1[i >> 1] >> ((i & 1u) * 16u)) & 0xffffu) / 65535.0;
  return uintBitsToFloat(i1[i]);
}
float e2(int x, int y) {
  const uint i = uint(clamp(y, 0, pc.height - 1) * pc.stride + clamp(x, 0, pc.width - 1) + pc.in_origin);
  if (PIXEL == 0) return float((i2[i >> 2] >> ((i & 3u) * 8u)) & 0xffu) / 255.0;
  if (PIXEL == 1) return float((i2[i >> 1] >> ((i & 1u) * 16u)) & 0xffffu) / 65535.0;
  return uintBitsToFloat(i2[i]);
}

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  if (id >= uint(pc.width) * uint(pc.rows)) return;
  const int row = int(id / uint(pc.width));
  const int y = pc.y_first + row;
  const int x = int(id) - row * pc.width;
  const float a00 = e1(x, y), a10 = e1(x + 1, y), a01 = e1(x, y + 1), a11 = e1(x + 1, y + 1);
  const float b00 = e2(x, y), b10 = e2(x + 1, y), b01 = e2(x, y + 1), b11 = e2(x + 1, y + 1);
  const uint o = uint(y * pc.stride + x + pc.out_origin);
  ix[o] = 0.25 * ((a10 - a00) + (a11 - a01) + (b10 - b00) + (b11 - b01));
  iy[o] = 0.25 * ((a01 - a00) + (a11 - a10) + (b01 - b00) + (b11 - b10));
  it[o] = 0.25 * ((b00 - a00) + (b10 - a10) + (b01 - a01) + (b11 - a11));
}
