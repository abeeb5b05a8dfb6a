// kernels/horn_schunck/horn_schunck.comp - K4 (SPEC.md, IDAAS eq. 11), one colour step per
// dispatch (the plain schedule; horn_schunck_jacobi.comp is its Jacobi sweep,
// horn_schunck_fused.comp the tiled schedule):
//   ū = 1/6 [u(x±1,y) + u(x,y±1)] + 1/12 [u(x±1,y±1)]   (replicate border)
//   u ← ū - Ix (Ix ū + Iy v̄ + It) / (α² + Ix² + Iy²),  v likewise with Iy.
// colour 0..3: one colour c = (x mod 2) + 2 (y mod 2) of the four-colour Gauss-Seidel order,
// in place (u_in and u_out are the same buffer); no two pixels of one colour touch in the
// 3x3 stencil, so the step is race-free. SOR: u ← (1-ω) u + ω u_GS (ω = 1: Gauss-Seidel).
#version 450

layout(local_size_x_id = 0) in;

layout(std430, set = 0, binding = 0) readonly buffer Ix { float ix[]; };
layout(std430, set = 0, binding = 1) readonly buffer Iy { float iy[]; };
layout(std430, set = 0, binding = 2) readonly buffer It { float it[]; };
layout(std430, set = 0, binding = 3) buffer Uin { float u_in[]; };
layout(std430, set = 0, binding = 4) buffer Vin { float v_in[]; };
layout(std430, set = 0, binding = 5) buffer Uout { float u_out[]; };
layout(std430, set = 0, binding = 6) buffer Vout { float v_out[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;
  int colour;    // 0..3
  float alpha2;  // α²
  float omega;   // 1 for Gauss-Seidel
} pc;

float mean(bool of_u, int x, int y) {
  const int xm = max(x - 1, 0), xp = min(x + 1, pc.width - 1);
  const int ym = max(y - 1, 0) * pc.stride, yp = min(y + 1, pc.height - 1) * pc.stride, yc = y * pc.stride;
  if (of_u)
    return (u_in[yc + xm] + u_in[yc + xp] + u_in[ym + x] + u_in[yp + x]) / 6.0 +
           (u_in[ym + xm] + u_in[ym + xp] + u_in[yp + xm] + u_in[yp + xp]) / 12.0;
  return (v_in[yc + xm] + v_in[yc + xp] + v_in[ym + x] + v_in[yp + x]) / 6.0 +
         (v_in[ym + xm] + v_in[ym + xp] + v_in[yp + xm] + v_in[yp + xp]) / 12.0;
}

void update(int x, int y) {
  const int p = y * pc.stride + x;
  const float ub = mean(true, x, y), vb = mean(false, x, y);
  const float gx = ix[p], gy = iy[p];
  const float t = (gx * ub + gy * vb + it[p]) / (pc.alpha2 + gx * gx + gy * gy);
  const float u_gs = ub - gx * t, v_gs = vb - gy * t;
  u_out[p] = (1.0 - pc.omega) * u_in[p] + pc.omega * u_gs;
  v_out[p] = (1.0 - pc.omega) * v_in[p] + pc.omega * v_gs;
}

// RUN pixels of the colour in one row per invocation (every other pixel): one pixel per
// invocation was dominated by per-invocation overhead on lavapipe.
const int RUN = 16;

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  const int cx = pc.colour & 1, cy = pc.colour >> 1;
  const int nx = (pc.width - cx + 1) / 2, ny = (pc.height - cy + 1) / 2;
  const int runs = (nx + RUN - 1) / RUN;
  if (id >= uint(runs) * uint(ny)) return;
  const int j = int(id) / runs;
  const int i0 = (int(id) - j * runs) * RUN;
  for (int k = 0; k < RUN && i0 + k < nx; ++k) update(cx + 2 * (i0 + k), cy + 2 * j);
}
