// kernels/horn_schunck/horn_schunck_jacobi.comp - K4 (SPEC.md, IDAAS eq. 11), one Jacobi
// sweep per dispatch, the same update as horn_schunck.comp's colour < 0 branch:
//   ū = 1/6 [u(x±1,y) + u(x,y±1)] + 1/12 [u(x±1,y±1)]   (replicate border)
//   u ← ū - Ix (Ix ū + Iy v̄ + It) / (α² + Ix² + Iy²),  v likewise with Iy.
// Schedule: RUN = 16 pixels of a row per invocation, every array read and written as vec4.
// Why: llvmpipe (lavapipe) compiles each storage-buffer access into a loop over the SIMD
// lanes with a scalar load per lane, and the components of one vec4 access share one such
// loop (backends/vulkan/README.md, "Why lavapipe is slower than PoCL"). The scalar form
// costs 21 accesses per pixel (8 + 8 neighbours, 3 gradients, 2 stores); here an invocation
// reads 3 rows x 6 vec4 of u and of v, 4 vec4 of each gradient and writes 4 vec4 of u and v:
// 56 accesses per 16 pixels. The neighbours come from registers (constant indices).
// Layout: rows padded to a multiple of 16 floats and origins multiples of 4 (the host binds
// rows at 16-byte aligned offsets, bands.h), so a run is 4 whole, aligned vec4. Padding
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

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;    // floats per row, a multiple of RUN
  float alpha2;  // α²
  int y_first;   // the band of rows this dispatch updates, [y_first, y_end)
  int y_end;     // (backends/vulkan/bands.h)
  int g_origin;  // element of (0, 0) in the bound parts of Ix, Iy, It (<= 0, a multiple of 4)
  int in_origin;   // same for Uin, Vin (the band's rows and one more each side)
  int out_origin;  // same for Uout, Vout
} pc;

const int RUN = 16;
const int B = RUN / 4;  // vec4 per run

// Rows y-1, y, y+1 (clamped) of u and v, vec4 blocks x0/4 - 1 .. x0/4 + B.
vec4 u_row[3][B + 2], v_row[3][B + 2];

// Horizontal neighbours of block b of row r, replicated at the image's first and last column.
vec4 left(vec4 prev, vec4 c, bvec4 first) { return mix(vec4(prev.w, c.xyz), c, first); }
vec4 right(vec4 c, vec4 next, bvec4 last) { return mix(vec4(c.yzw, next.x), c, last); }

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  const int runs = pc.stride / RUN;
  if (id >= uint(runs) * uint(pc.y_end - pc.y_first)) return;
  const int row = int(id) / runs;
  const int y = pc.y_first + row;
  const int x0 = (int(id) - row * runs) * RUN;
  const int ys[3] = int[3](max(y - 1, 0), y, min(y + 1, pc.height - 1));
  // Blocks outside the row are clamped to it: their values are only used where the border
  // replicates the centre instead.
  const int last_block = pc.stride / 4 - 1;
  [[unroll]] for (int r = 0; r < 3; ++r) {
    const int base = (ys[r] * pc.stride + pc.in_origin) / 4;
    [[unroll]] for (int b = 0; b < B + 2; ++b) {
      const int c = clamp(x0 / 4 - 1 + b, 0, last_block);
      u_row[r][b] = u_in[base + c];
      v_row[r][b] = v_in[base + c];
    }
  }
  const int g = (y * pc.stride + pc.g_origin + x0) / 4, o = (y * pc.stride + pc.out_origin + x0) / 4;
  [[unroll]] for (int b = 0; b < B; ++b) {
    const ivec4 x = ivec4(x0 + 4 * b) + ivec4(0, 1, 2, 3);
    const bvec4 first = equal(x, ivec4(0)), last = equal(x, ivec4(pc.width - 1));
    // Same sums in the same order as horn_schunck.comp's mean().
    const vec4 ul0 = left(u_row[0][b], u_row[0][b + 1], first), ur0 = right(u_row[0][b + 1], u_row[0][b + 2], last);
    const vec4 ul1 = left(u_row[1][b], u_row[1][b + 1], first), ur1 = right(u_row[1][b + 1], u_row[1][b + 2], last);
    const vec4 ul2 = left(u_row[2][b], u_row[2][b + 1], first), ur2 = right(u_row[2][b + 1], u_row[2][b + 2], last);
    const vec4 vl0 = left(v_row[0][b], v_row[0][b + 1], first), vr0 = right(v_row[0][b + 1], v_row[0][b + 2], last);
    const vec4 vl1 = left(v_row[1][b], v_row[1][b + 1], first), vr1 = right(v_row[1][b + 1], v_row[1][b + 2], last);
    const vec4 vl2 = left(v_row[2][b], v_row[2][b + 1], first), vr2 = right(v_row[2][b + 1], v_row[2][b + 2], last);
    const vec4 ub = (ul1 + ur1 + u_row[0][b + 1] + u_row[2][b + 1]) / 6.0 + (ul0 + ur0 + ul2 + ur2) / 12.0;
    const vec4 vb = (vl1 + vr1 + v_row[0][b + 1] + v_row[2][b + 1]) / 6.0 + (vl0 + vr0 + vl2 + vr2) / 12.0;
    const vec4 gx = ix[g + b], gy = iy[g + b];
    const vec4 t = (gx * ub + gy * vb + it[g + b]) / (pc.alpha2 + gx * gx + gy * gy);
    const bvec4 inside = lessThan(x, ivec4(pc.width));
    u_out[o + b] = mix(vec4(0.0), ub - gx * t, inside);
    v_out[o + b] = mix(vec4(0.0), vb - gy * t, inside);
  }
}
