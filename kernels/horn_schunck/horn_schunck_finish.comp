// kernels/horn_schunck/horn_schunck_finish.comp - K4 outputs on request: |w|² = u² + v²
// (f32) and the mask |w|² > τ (u8 0/255). One invocation per 4 pixels of a row, so each
// writes one whole word of the packed u8 mask (rows padded to 16 pixels by the host).
#version 450

layout(local_size_x_id = 0) in;

layout(std430, set = 0, binding = 0) readonly buffer U { float u[]; };
layout(std430, set = 0, binding = 1) readonly buffer V { float v[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Mag { float mag[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Mask { uint mask[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;
  uint flags;   // 1: write magnitude, 2: write mask
  float tau;    // the largest float <= τ, so m > tau in float equals m > τ in double
} pc;

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  const int words = pc.stride / 4;
  if (id >= uint(words) * uint(pc.height)) return;
  const int y = int(id) / words;
  const int x0 = (int(id) - y * words) * 4;
  uint bits = 0u;
  for (int k = 0; k < 4; ++k) {
    const int x = min(x0 + k, pc.width - 1);  // padding columns repeat the last pixel
    const int o = y * pc.stride + x;
    precise float m2 = u[o] * u[o] + v[o] * v[o];
    if ((pc.flags & 1u) != 0u && x0 + k < pc.width) mag[o] = m2;
    if (m2 > pc.tau) bits |= 255u << (8 * k);
  }
  if ((pc.flags & 2u) != 0u) mask[uint(y * pc.stride + x0) / 4u] = bits;
}
