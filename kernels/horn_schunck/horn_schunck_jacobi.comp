// kernels/horn_schunck/horn_schunck_jacobi.comp - K4 (SPEC.md, IDAAS eq. 11), one Jacobi
// sweep per dispatch, the same update as horn_schunck.comp's colour steps without SOR:
//   ū = 1/6 [u(x±1,y) + u(x,y±1)] + 1/12 [u(x±1,y±1)]   (replicate border)
//   u ← ū - Ix (Ix ū + Iy v̄ + It) / (α² + Ix² + Iy²),  v likewise with Iy.
// Schedule: a block of RUN = 16 pixels x ROWS = 4 rows per invocation, arrays read and
// written as vec4, each input row of u and v read once for the block's 3 output rows that
// use it. Why: llvmpipe (lavapipe) compiles each storage-buffer access into a loop over the
// SIMD lanes with a bounds check and a scalar load per lane and word (one loop for the
// components of a vector access), so the cost follows the accesses and words per pixel
// (backends/vulkan/README.md, "Why lavapipe is slower than PoCL"). One pixel at a time
// costs 21 scalar accesses per pixel; here a block reads 6 rows x (4 vec4 + 2 side floats)
// of u and of v, 4 vec4 per row of each gradient and writes 4 vec4 per row of u and v:
// 152 accesses, 8.4 words per pixel. Neighbours come from registers (constant indices).
// Layout: rows padded to a multiple of 16 floats and buffers bound whole, so a run is 4
// whole, aligned vec4. Padding
// columns of the outputs are written as 0 and never read by the stencil.
#version 450
#extension GL_EXT_control_flow_attributes : require

layout(local_size_x_id = 0) in;

layout(std430, set = 0, binding = 0) readonly buffer Ix { vec4 ix[]; };
layout(std430, set = 0, binding = 1) readonly buffer Iy { vec4 iy[]; };
layout(std430, set = 0, binding = 2) readonly buffer It { vec4 it[]; };
layout(std430, set = 0, binding = 3) readonly buffer Uin { vec4 u_in[]; };
layout(std430, set = 0, binding = 4) readonly buffer Vin { vec4 v_in[]; };
layout(std430, set = 0, binding = 5) writeonly buffer Uout { vec4 u_out[]; };
layout(std430, set = 0, binding = 6) writeonly buffer Vout { vec4 v_out[]; };
// The same Uin, Vin as floats, for the one pixel either side of a run.
layout(std430, set = 0, binding = 3) readonly buffer UinS { float u_in_s[]; };
layout(std430, set = 0, binding = 4) readonly buffer VinS { float v_in_s[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;    // floats per row, a multiple of RUN
  float alpha2;  // α²
} pc;

const int RUN = 16;
const int B = RUN / 4;  // vec4 per run
const int ROWS = 4;     // output rows per invocation (ROWS in backends/vulkan/horn_schunck.cpp)

// Rows y0 - 1 .. y0 + ROWS (clamped to the image) of u and v: the run as B vec4 and the
// pixels x0 - 1 and x0 + 16 (where they are in the image; else unused).
vec4 u_run[ROWS + 2][B], v_run[ROWS + 2][B];
float u_left[ROWS + 2], u_right[ROWS + 2], v_left[ROWS + 2], v_right[ROWS + 2];

// Horizontal neighbours of a vec4 c, replicated at the image's first and last column.
vec4 left(float prev, vec4 c, bvec4 first) { return mix(vec4(prev, c.xyz), c, first); }
vec4 right(vec4 c, float next, bvec4 last) { return mix(vec4(c.yzw, next), c, last); }

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  const int runs = pc.stride / RUN;
  const int blocks_y = (pc.height + ROWS - 1) / ROWS;
  if (id >= uint(runs) * uint(blocks_y)) return;
  const int by = int(id) / runs;
  const int y0 = by * ROWS;
  const int x0 = (int(id) - by * runs) * RUN;
  // Rows past the image are read clamped to its last row and their outputs skipped.
  const bool has_left = x0 > 0, has_right = x0 + RUN < pc.width;
  [[unroll]] for (int j = 0; j < ROWS + 2; ++j) {
    const int base = clamp(y0 - 1 + j, 0, pc.height - 1) * pc.stride + x0;
    [[unroll]] for (int b = 0; b < B; ++b) {
      u_run[j][b] = u_in[base / 4 + b];
      v_run[j][b] = v_in[base / 4 + b];
    }
    u_left[j] = has_left ? u_in_s[base - 1] : 0.0;
    v_left[j] = has_left ? v_in_s[base - 1] : 0.0;
    u_right[j] = has_right ? u_in_s[base + RUN] : 0.0;
    v_right[j] = has_right ? v_in_s[base + RUN] : 0.0;
  }
  [[unroll]] for (int r = 0; r < ROWS; ++r) {
    const int y = y0 + r;
    if (y >= pc.height) continue;
    const int g = (y * pc.stride + x0) / 4;
    [[unroll]] for (int b = 0; b < B; ++b) {
      const ivec4 x = ivec4(x0 + 4 * b) + ivec4(0, 1, 2, 3);
      const bvec4 first = equal(x, ivec4(0)), last = equal(x, ivec4(pc.width - 1));
      vec4 ul[3], uc[3], ur[3], vl[3], vc[3], vr[3];  // rows y - 1, y, y + 1
      [[unroll]] for (int d = 0; d < 3; ++d) {
        const int j = r + d;
        uc[d] = u_run[j][b];
        vc[d] = v_run[j][b];
        ul[d] = left(b > 0 ? u_run[j][b - 1].w : u_left[j], uc[d], first);
        vl[d] = left(b > 0 ? v_run[j][b - 1].w : v_left[j], vc[d], first);
        ur[d] = right(uc[d], b < B - 1 ? u_run[j][b + 1].x : u_right[j], last);
        vr[d] = right(vc[d], b < B - 1 ? v_run[j][b + 1].x : v_right[j], last);
      }
      // Same sums in the same order as horn_schunck.comp's mean().
      const vec4 ub = (ul[1] + ur[1] + uc[0] + uc[2]) / 6.0 + (ul[0] + ur[0] + ul[2] + ur[2]) / 12.0;
      const vec4 vb = (vl[1] + vr[1] + vc[0] + vc[2]) / 6.0 + (vl[0] + vr[0] + vl[2] + vr[2]) / 12.0;
      const vec4 gx = ix[g + b], gy = iy[g + b];
      const vec4 t = (gx * ub + gy * vb + it[g + b]) / (pc.alpha2 + gx * gx + gy * gy);
      const bvec4 inside = lessThan(x, ivec4(pc.width));
      u_out[g + b] = mix(vec4(0.0), ub - gx * t, inside);
      v_out[g + b] = mix(vec4(0.0), vb - gy * t, inside);
    }
  }
}
