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
#extension GL_EXT_control_flow_attributes : require

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const int PIXEL = 0;     // 0 u8, 1 u16, 2 f32
layout(constant_id = 2) const bool HAS_MASK = false;
// Pixels per invocation: 16 (per-invocation overhead dominated one pixel per invocation on
// lavapipe: 0.8 s for a 16 MP map with no pixel above threshold), 1 for large radii where
// the full window scans of one run could pass llvmpipe's loop limit (see candidate()).
layout(constant_id = 3) const int RUN = 16;

// Maps as uvec4: a run of 16 pixels is 1 (u8), 2 (u16) or 4 (f32) whole, aligned uvec4 (rows
// padded to 16 pixels, buffers bound whole). llvmpipe turns
// every storage-buffer access into a loop over the SIMD lanes with one scalar load per lane,
// and the 4 words of a uvec4 access share that loop, so the run's thresholds and 3x3 rings
// are read with few wide accesses and tested in registers (backends/vulkan/README.md, "Why
// lavapipe is slower than PoCL"). A single word w is resp[w >> 2][w & 3].
layout(std430, set = 0, binding = 0) readonly buffer Response { uvec4 resp[]; };
layout(std430, set = 0, binding = 1) readonly buffer Mask { uvec4 mask[]; };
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
} pc;

const int PPW = PIXEL == 0 ? 4 : (PIXEL == 1 ? 2 : 1);  // pixels per word
const int PPV = 4 * PPW;                                 // pixels per uvec4
const int VR = 16 / PPV;                                 // uvec4 per run of 16 pixels

uint word(uint w) { return resp[w >> 2u][w & 3u]; }

float value(int x, int y) {
  const uint i = uint(y * pc.stride + x);
  if (PIXEL == 0) return float((word(i >> 2) >> ((i & 3u) * 8u)) & 0xffu);
  if (PIXEL == 1) return float((word(i >> 1) >> ((i & 1u) * 16u)) & 0xffffu);
  return uintBitsToFloat(word(i));
}

bool above(float r) {
  if (PIXEL == 2) return r > pc.threshold_f32;
  return r > float(pc.threshold_int);
}

bool masked_out(int x, int y) {
  if (!HAS_MASK) return false;
  const uint i = uint(y * pc.stride + x);
  return ((mask[i >> 4u][(i >> 2u) & 3u] >> ((i & 3u) * 8u)) & 0xffu) == 0u;
}

// Whether p' with response r2 keeps (x, y) with response r from being a candidate; `after`:
// p' comes after p in raster order (a tie is then fine).
bool beats(float r2, float r, bool after) { return !(r2 < r || (r2 == r && after)); }

// The full window scan (SPEC K2) of (x, y) with response r, after its threshold and mask.
bool window_clear(int x, int y, float r) {
  // Rows in chunks of 8 pixels: the chunk's loop has a constant trip count and unrolls, so
  // a window costs (2q+1) ceil((2q+1)/8) loop iterations. llvmpipe (lavapipe) silently ends
  // every loop once an invocation has run 65535 iterations (morph.comp): a pixel-by-pixel
  // scan of (2q+1)^2 reads passes that from q ~ 128 and would report pixels whose beater lies
  // late in the window. The host picks RUN so that a run's full scans stay below the limit.
  const int q = pc.radius;
  const int x_lo = max(0, x - q), x_hi = min(pc.width - 1, x + q);
  for (int yy = max(0, y - q); yy <= min(pc.height - 1, y + q); ++yy) {
    for (int xc = x_lo; xc <= x_hi; xc += 8) {
      bool beaten = false;
      for (int j = 0; j < 8; ++j) {
        const int xx = xc + j;
        if (xx <= x_hi) {
          const bool after = yy > y || (yy == y && xx > x);
          // (x, y) itself has r2 == r and is not after: skip it explicitly.
          beaten = beaten || (beats(value(xx, yy), r, after) && (xx != x || yy != y));
        }
      }
      if (beaten) return false;
    }
  }
  return true;
}

// RUN == 1 (large radii): one pixel, scalar reads; the 3x3 ring first (most pixels above
// the threshold lose to a direct neighbour; the full scan repeats these pixels, the result
// is unchanged).
bool candidate(int x, int y, float r) {
  if (masked_out(x, y) || !above(r)) return false;
  for (int yy = max(0, y - 1); yy <= min(pc.height - 1, y + 1); ++yy)
    for (int xx = max(0, x - 1); xx <= min(pc.width - 1, x + 1); ++xx)
      if (beats(value(xx, yy), r, yy > y || (yy == y && xx > x)) && (xx != x || yy != y)) return false;
  return window_clear(x, y, r);
}

void emit(int x, int y, float r) {
  const uint slot = atomicAdd(result.count, 1u);
  if (slot < pc.capacity) {
    result.items[2u * slot] = uint(y * pc.width + x);
    result.items[2u * slot + 1u] = floatBitsToUint(r);
  }
}

// ---- RUN == 16: a row's run x0 .. x0 + 15 (x0 a multiple of 16)

// The full window scan as window_clear(), each row's span read as whole uvec4 (PPV pixels
// each; ceil((2q+1)/PPV) + 1 of them, one loop iteration each: the host's RUN choice counts
// them against llvmpipe's loop limit).
bool window_clear_wide(int x, int y, float r) {
  const int q = pc.radius;
  const int x_lo = max(0, x - q), x_hi = min(pc.width - 1, x + q);
  const int b_lo = x_lo / PPV, b_hi = x_hi / PPV;
  for (int yy = max(0, y - q); yy <= min(pc.height - 1, y + q); ++yy) {
    const int row0 = yy * pc.stride / PPV;  // stride is a multiple of PPV
    for (int bi = b_lo; bi <= b_hi; ++bi) {
      const uvec4 qv = resp[row0 + bi];
      const int xb = bi * PPV;  // x of the block's first pixel
      bool beaten = false;
      [[unroll]] for (int k = 0; k < PPV; ++k) {
        const int xx = xb + k;
        float r2;
        if (PIXEL == 0) r2 = float((qv[k >> 2] >> (8 * (k & 3))) & 0xffu);
        else if (PIXEL == 1) r2 = float((qv[k >> 1] >> (16 * (k & 1))) & 0xffffu);
        else r2 = uintBitsToFloat(qv[k]);
        const bool after = yy > y || (yy == y && xx > x);
        beaten = beaten || (xx >= x_lo && xx <= x_hi && beats(r2, r, after) && (xx != x || yy != y));
      }
      if (beaten) return false;
    }
  }
  return true;
}

// ext[j] is pixel x0 - 1 + j of a row (j = 0 .. 17): the run and one pixel either side.
float ext[3][18];  // rows y - 1, y, y + 1

// The run of row yy into ext[row][1 .. 16], from VR uvec4 starting at word w0.
void load_run(int row, uint w0) {
  uvec4 q[4];
  [[unroll]] for (int b = 0; b < VR; ++b) q[b] = resp[(w0 >> 2u) + uint(b)];
  [[unroll]] for (int k = 0; k < 16; ++k) {
    if (PIXEL == 0) ext[row][k + 1] = float((q[0][k >> 2] >> (8 * (k & 3))) & 0xffu);
    else if (PIXEL == 1) ext[row][k + 1] = float((q[k >> 3][(k >> 1) & 3] >> (16 * (k & 1))) & 0xffffu);
    else ext[row][k + 1] = uintBitsToFloat(q[k >> 2][k & 3]);
  }
}

// The pixels either side of the run (x0 - 1, x0 + 16) of row yy into ext[row][0], [17],
// where they exist (else they are never compared).
void load_sides(int row, int x0, int yy) {
  ext[row][0] = x0 > 0 ? value(x0 - 1, yy) : 0.0;
  ext[row][17] = x0 + 16 < pc.width ? value(x0 + 16, yy) : 0.0;
}

void run16(int x0, int y) {
  const uint w_of = uint(y * pc.stride + x0) / uint(PPW);
  load_run(1, w_of);
  bool alive[16];
  bool any = false;
  uvec4 m = uvec4(0xffffffffu);
  if (HAS_MASK) m = mask[uint(y * pc.stride + x0) >> 4u];
  [[unroll]] for (int k = 0; k < 16; ++k) {
    const bool kept = !HAS_MASK || ((m[k >> 2] >> (8 * (k & 3))) & 0xffu) != 0u;
    alive[k] = x0 + k < pc.width && kept && above(ext[1][k + 1]);
    any = any || alive[k];
  }
  if (!any) return;  // most runs
  // The 3x3 rings from registers: rows above and below, and the side pixels.
  const bool up = y > 0, down = y < pc.height - 1;
  const uint row_words = uint(pc.stride / PPW);
  if (up) load_run(0, w_of - row_words);
  if (down) load_run(2, w_of + row_words);
  if (up) load_sides(0, x0, y - 1);
  load_sides(1, x0, y);
  if (down) load_sides(2, x0, y + 1);
  [[unroll]] for (int k = 0; k < 16; ++k) {
    if (!alive[k]) continue;
    const float r = ext[1][k + 1];
    const bool left = x0 + k > 0, right = x0 + k + 1 < pc.width;
    bool lost = (left && beats(ext[1][k], r, false)) || (right && beats(ext[1][k + 2], r, true));
    if (up) lost = lost || beats(ext[0][k + 1], r, false) || (left && beats(ext[0][k], r, false)) ||
                   (right && beats(ext[0][k + 2], r, false));
    if (down) lost = lost || beats(ext[2][k + 1], r, true) || (left && beats(ext[2][k], r, true)) ||
                     (right && beats(ext[2][k + 2], r, true));
    alive[k] = !lost;
  }
  // Survivors of the ring are never horizontal neighbours (one of two would beat the
  // other), so at most 8 full scans per run; one copy of the scan, in a loop over them.
  uint survivors = 0u;
  [[unroll]] for (int k = 0; k < 16; ++k)
    if (alive[k]) survivors |= 1u << k;
  while (survivors != 0u) {
    const int k = findLSB(survivors);
    survivors &= survivors - 1u;
    const float r = value(x0 + k, y);
    if (window_clear_wide(x0 + k, y, r)) emit(x0 + k, y, r);
  }
}

void main() {
  const uint id = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  const int runs_per_row = pc.stride / RUN;
  if (id >= uint(runs_per_row) * uint(pc.height)) return;
  const int y = int(id) / runs_per_row;
  const int x0 = (int(id) - y * runs_per_row) * RUN;
  if (RUN == 16) {
    run16(x0, y);
    return;
  }
  for (int k = 0; k < RUN; ++k) {
    const int x = x0 + k;
    if (x >= pc.width) break;
    const float r = value(x, y);
    if (candidate(x, y, r)) emit(x, y, r);
  }
}
