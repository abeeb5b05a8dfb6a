// kernels/pyramid_flow/pyramid_flow.comp - K5's device steps (SPEC K5) for the Vulkan
// backend, one step per specialisation (OP): range, normalise, blur rows / columns, 2x2
// reduction, bilinear prolongation, central differences, bicubic warp with It. The K4
// sweeps are horn_schunck.comp / horn_schunck_jacobi.comp themselves. One pixel per
// invocation (RANGE: a run of RUN pixels); all reads replicate at the border. Images are
// whole buffers, rows `stride` elements apart (the host binds them whole: one band).
#version 450

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int OP = 0;
layout(constant_id = 2) const int PIXEL = 2;  // frames of RANGE / NORMALISE: 0 u8, 1 u16, 2 f32

const int RANGE = 0, NORMALISE = 1, BLUR_ROWS = 2, BLUR_COLS = 3, REDUCE = 4, PROLONG = 5, GRADIENT = 6, WARP = 7;

layout(std430, set = 0, binding = 0) buffer B0 { float f0[]; };
layout(std430, set = 0, binding = 1) buffer B1 { float f1[]; };
layout(std430, set = 0, binding = 2) buffer B2 { float f2[]; };
layout(std430, set = 0, binding = 3) buffer B3 { float f3[]; };
layout(std430, set = 0, binding = 4) buffer B4 { float f4[]; };
layout(std430, set = 0, binding = 5) buffer B5 { float f5[]; };
layout(std430, set = 0, binding = 6) buffer B6 { float f6[]; };
layout(std430, set = 0, binding = 7) buffer B7 { float f7[]; };
layout(std430, set = 0, binding = 8) buffer B8 { float f8[]; };
// Frames as packed words (RANGE, NORMALISE), and RANGE's result as ordered keys.
layout(std430, set = 0, binding = 0) buffer W0 { uint w0[]; };
layout(std430, set = 0, binding = 1) buffer W1 { uint w1[]; };
layout(std430, set = 0, binding = 8) buffer R8 { uint keys[]; };

layout(push_constant) uniform Push {
  int width;   // the image the step writes (RANGE, NORMALISE: the frame)
  int height;
  int stride;  // its row stride in elements
  int width2;  // the other image of REDUCE (input) and PROLONG (coarse input)
  int height2;
  int stride2;
  int radius;  // BLUR: weights f7[0 .. 2 radius]
  float lo;    // NORMALISE: (f(I) - lo) / range
  float range;
} pc;

const int RUN = 64;

// Raw pixel value at element i of a frame (u8, u16 packed in words; f32 as bits).
float raw0(uint i) {
  if (PIXEL == 0) return float((w0[i >> 2] >> ((i & 3u) * 8u)) & 0xffu);
  if (PIXEL == 1) return float((w0[i >> 1] >> ((i & 1u) * 16u)) & 0xffffu);
  return uintBitsToFloat(w0[i]);
}
float raw1(uint i) {
  if (PIXEL == 0) return float((w1[i >> 2] >> ((i & 3u) * 8u)) & 0xffu);
  if (PIXEL == 1) return float((w1[i >> 1] >> ((i & 1u) * 16u)) & 0xffffu);
  return uintBitsToFloat(w1[i]);
}
// A key whose unsigned order is the float order (for atomicMin / atomicMax).
uint key_of(float f) {
  const uint u = floatBitsToUint(f);
  return (u & 0x80000000u) != 0u ? ~u : (u | 0x80000000u);
}

int at(int x, int y, int s) { return y * s + x; }
int cl(int v, int n) { return clamp(v, 0, n - 1); }

// Keys' cubic convolution weights (a = -0.5) of taps -1, 0, 1, 2 at fraction t.
vec4 keys4(float t) {
  const float t2 = t * t, t3 = t2 * t;
  return vec4(-0.5 * t3 + t2 - 0.5 * t, 1.5 * t3 - 2.5 * t2 + 1.0, -1.5 * t3 + 2.0 * t2 + 0.5 * t, 0.5 * t3 - 0.5 * t2);
}

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  const int W = pc.width, H = pc.height, S = pc.stride;
  if (OP == RANGE) {
    const int runs = (W + RUN - 1) / RUN;
    if (id >= uint(runs) * uint(H)) return;
    const int y = int(id) / runs, x0 = (int(id) - y * runs) * RUN;
    float mn = raw0(uint(at(x0, y, S))), mx = mn;
    for (int x = x0; x < min(x0 + RUN, W); ++x) {
      const uint i = uint(at(x, y, S));
      const float a = raw0(i), b = raw1(i);
      mn = min(mn, min(a, b));
      mx = max(mx, max(a, b));
    }
    atomicMin(keys[0], key_of(mn));
    atomicMax(keys[1], key_of(mx));
    return;
  }
  if (id >= uint(W) * uint(H)) return;
  const int y = int(id) / W, x = int(id) - y * W;
  const int o = at(x, y, S);
  if (OP == NORMALISE) {
    const float scale = PIXEL == 0 ? 255.0 : (PIXEL == 1 ? 65535.0 : 1.0);
    const float f = PIXEL == 2 ? raw0(uint(o)) : raw0(uint(o)) / scale;
    f2[o] = (f - pc.lo) / pc.range;
  } else if (OP == BLUR_ROWS) {
    float s = 0.0;
    for (int t = -pc.radius; t <= pc.radius; ++t) s += f7[t + pc.radius] * f2[at(cl(x + t, W), y, S)];
    f3[o] = s;
  } else if (OP == BLUR_COLS) {
    float s = 0.0;
    for (int t = -pc.radius; t <= pc.radius; ++t) s += f7[t + pc.radius] * f2[at(x, cl(y + t, H), S)];
    f3[o] = s;
  } else if (OP == REDUCE) {
    const int w2 = pc.width2, h2 = pc.height2, s2 = pc.stride2;
    const int xa = cl(2 * x, w2), xb = cl(2 * x + 1, w2), ya = cl(2 * y, h2), yb = cl(2 * y + 1, h2);
    f3[o] = 0.25 * (((f2[at(xa, ya, s2)] + f2[at(xb, ya, s2)]) + f2[at(xa, yb, s2)]) + f2[at(xb, yb, s2)]);
  } else if (OP == PROLONG) {
    const int w2 = pc.width2, h2 = pc.height2, s2 = pc.stride2;
    const float px = (float(x) - 0.5) * 0.5, py = (float(y) - 0.5) * 0.5;
    const float x0 = floor(px), y0 = floor(py), fx = px - x0, fy = py - y0;
    const int ix = int(x0), iy = int(y0);
    const int xa = cl(ix, w2), xb = cl(ix + 1, w2), ya = cl(iy, h2), yb = cl(iy + 1, h2);
    const float top = (1.0 - fx) * f2[at(xa, ya, s2)] + fx * f2[at(xb, ya, s2)];
    const float bot = (1.0 - fx) * f2[at(xa, yb, s2)] + fx * f2[at(xb, yb, s2)];
    f3[o] = 2.0 * ((1.0 - fy) * top + fy * bot);
  } else if (OP == GRADIENT) {
    f3[o] = 0.5 * (f2[at(cl(x + 1, W), y, S)] - f2[at(cl(x - 1, W), y, S)]);
    f4[o] = 0.5 * (f2[at(x, cl(y + 1, H), S)] - f2[at(x, cl(y - 1, H), S)]);
  } else if (OP == WARP) {
    // bindings: 0 A, 1 B, 2 Bx, 3 By, 4 u, 5 v, 6 Ix, 7 Iy, 8 It
    const float uu = f4[o], vv = f5[o];
    // Far outside, every tap is the replicated edge: clamp first so int() stays defined.
    const float px = clamp(float(x) + uu, -4.0, float(W) + 4.0), py = clamp(float(y) + vv, -4.0, float(H) + 4.0);
    const float x0 = floor(px), y0 = floor(py);
    const vec4 wx = keys4(px - x0), wy = keys4(py - y0);
    const int ix0 = int(x0), iy0 = int(y0);
    float sb = 0.0, sx = 0.0, sy = 0.0;
    for (int j = 0; j < 4; ++j) {
      const int row = cl(iy0 - 1 + j, H) * S;
      float rb = 0.0, rx = 0.0, ry = 0.0;
      for (int i = 0; i < 4; ++i) {
        const int k = row + cl(ix0 - 1 + i, W);
        rb += wx[i] * f1[k];
        rx += wx[i] * f2[k];
        ry += wx[i] * f3[k];
      }
      sb += wy[j] * rb;
      sx += wy[j] * rx;
      sy += wy[j] * ry;
    }
    f6[o] = sx;
    f7[o] = sy;
    f8[o] = ((sb - f0[o]) - sx * uu) - sy * vv;
  }
}
