// kernels/select/select.comp - K2 (SPEC.md): p is a candidate iff mask(p) != 0, R(p) > T and
// every other p' in the (2q+1)^2 window (inside the image) has R(p') < R(p), or R(p') == R(p)
// with p' after p in raster order. Candidates are compacted with an
// atomic counter into (linear index, R bits) pairs. Their order in the list depends on thread
// timing, so the host sorts them by the SPEC key (R descending, y, x), which is total: the
// result is deterministic. Capacity: two candidates never lie in each other's window (each
// would have to beat the other), so a (q+1)x(q+1) block holds at most one and
// ceil(W/(q+1)) * ceil(H/(q+1)) entries always suffice.
// Storage as in morph.comp: uint words, rows padded to a multiple of 16 pixels. u8/u16 maps
// compare exactly as float (integers below 2^24).
#version 450

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int PIXEL = 0;     // 0 u8, 1 u16, 2 f32
layout(constant_id = 2) const bool HAS_MASK = false;
// Pixels per invocation: 16 (per-invocation overhead dominated one pixel per invocation on
// lavapipe: 0.8 s for a 16 MP map with no pixel above threshold), 1 for large radii where
// 16 window scans could pass llvmpipe's loop limit (see candidate()).
layout(constant_id = 3) const int RUN = 16;

layout(std430, set = 0, binding = 0) readonly buffer Response { uint resp[]; };
layout(std430, set = 0, binding = 1) readonly buffer Mask { uint mask[]; };
layout(std430, set = 0, binding = 2) buffer Out {
  uint count;     // candidates found (may exceed capacity only through a bug; the host checks)
  uint pad_;
  uint items[];   // 2 per candidate: y * width + x, R as float bits
} result;

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;
  int radius;
  float threshold_f32;   // f32 maps: R > threshold_f32
  int threshold_int;     // u8/u16 maps: R > threshold_int (clamped by the host to [-1, 65536])
  uint capacity;
  int y_first;      // the band of rows this dispatch tests (backends/vulkan/bands.h)
  int rows;
  int resp_origin;  // element of (0, 0) in the bound part of Response (<= 0)
  int mask_origin;  // same for Mask
} pc;

float value(int x, int y) {
  const uint i = uint(y * pc.stride + x + pc.resp_origin);
  if (PIXEL == 0) return float((resp[i >> 2] >> ((i & 3u) * 8u)) & 0xffu);
  if (PIXEL == 1) return float((resp[i >> 1] >> ((i & 1u) * 16u)) & 0xffffu);
  return uintBitsToFloat(resp[i]);
}

// Whether (x, y) is a candidate (SPEC K2); r is its response.
bool candidate(int x, int y, float r) {
  if (HAS_MASK) {
    const uint i = uint(y * pc.stride + x + pc.mask_origin);
    if (((mask[i >> 2] >> ((i & 3u) * 8u)) & 0xffu) == 0u) return false;
  }
  if (PIXEL == 2) {
    if (!(r > pc.threshold_f32)) return false;
  } else if (!(r > float(pc.threshold_int))) {
    return false;
  }
  const int q = pc.radius;
  // The 3x3 ring first: most pixels above the threshold lose to a direct neighbour (same
  // test as the full scan below, which repeats these pixels: the result is unchanged).
  for (int yy = max(0, y - 1); yy <= min(pc.height - 1, y + 1); ++yy) {
    for (int xx = max(0, x - 1); xx <= min(pc.width - 1, x + 1); ++xx) {
      const float r2 = value(xx, yy);
      const bool after = yy > y || (yy == y && xx > x);
      if (!(r2 < r || (r2 == r && after)) && (xx != x || yy != y)) return false;
    }
  }
  // Rows in chunks of 8 pixels: the chunk's loop has a constant trip count and unrolls, so
  // a window costs (2q+1) ceil((2q+1)/8) loop iterations. llvmpipe (lavapipe) silently ends
  // every loop once an invocation has run 65535 iterations (morph.comp): a pixel-by-pixel
  // scan of (2q+1)^2 reads passes that from q ~ 128 and would report pixels whose beater lies
  // late in the window. The host picks RUN so that RUN full scans stay below the limit.
  const int x_lo = max(0, x - q), x_hi = min(pc.width - 1, x + q);
  for (int yy = max(0, y - q); yy <= min(pc.height - 1, y + q); ++yy) {
    for (int xc = x_lo; xc <= x_hi; xc += 8) {
      bool beaten = false;
      for (int j = 0; j < 8; ++j) {
        const int xx = xc + j;
        if (xx <= x_hi) {
          const float r2 = value(xx, yy);
          const bool after = yy > y || (yy == y && xx > x);
          // (x, y) itself has r2 == r and is not after: skip it explicitly.
          beaten = beaten || (!(r2 < r || (r2 == r && after)) && (xx != x || yy != y));
        }
      }
      if (beaten) return false;
    }
  }
  return true;
}

// One invocation per run of RUN pixels of a row.
void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  const int runs_per_row = pc.stride / RUN;
  if (id >= uint(runs_per_row) * uint(pc.rows)) return;
  const int row = int(id) / runs_per_row;
  const int y = pc.y_first + row;
  const int x0 = (int(id) - row * runs_per_row) * RUN;
  for (int k = 0; k < RUN; ++k) {
    const int x = x0 + k;
    if (x >= pc.width) break;
    const float r = value(x, y);
    if (!candidate(x, y, r)) continue;
    const uint slot = atomicAdd(result.count, 1u);
    if (slot < pc.capacity) {
      result.items[2u * slot] = uint(y * pc.width + x);
      result.items[2u * slot + 1u] = floatBitsToUint(r);
    }
  }
}
