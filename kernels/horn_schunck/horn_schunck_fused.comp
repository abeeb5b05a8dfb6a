// kernels/horn_schunck/horn_schunck_fused.comp - K4 with K iterations fused per tile in
// shared memory (temporal blocking, SPEC "Tiles"). Same update as horn_schunck.comp.
// A work group owns a TILE x TILE block of outputs and loads u, v over the block plus a
// halo of HALO = K (Jacobi) or 4K (four-colour: one iteration is four dependent colour
// steps, each reading one pixel further). After step s only cells at least s+1 cells from
// the region's edge are exact, so each step updates only those; the TILE x TILE interior is
// exact after all K*steps. Region cells outside the image are never read: neighbour reads
// clamp the image coordinate (replicate border) before mapping it into the region.
// Reads (u_in, v_in), writes (u_out, v_out): other groups read this group's inputs as halo.
#version 450

layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(constant_id = 2) const int TILE = 32;
layout(constant_id = 3) const int K = 1;         // iterations fused
layout(constant_id = 4) const int VARIANT = 0;   // 0 Jacobi, 1 four-colour (GS / SOR)

const int HALO = VARIANT == 0 ? K : 4 * K;
const int R = TILE + 2 * HALO;                 // region side
const int CELLS = R * R;
// Jacobi ping-pongs two (u, v) pairs; the colour order updates one pair in place.
shared float s[(VARIANT == 0 ? 4 : 2) * CELLS];

layout(std430, set = 0, binding = 0) readonly buffer Ix { float ix[]; };
layout(std430, set = 0, binding = 1) readonly buffer Iy { float iy[]; };
layout(std430, set = 0, binding = 2) readonly buffer It { float it[]; };
layout(std430, set = 0, binding = 3) readonly buffer Uin { float u_in[]; };
layout(std430, set = 0, binding = 4) readonly buffer Vin { float v_in[]; };
layout(std430, set = 0, binding = 5) writeonly buffer Uout { float u_out[]; };
layout(std430, set = 0, binding = 6) writeonly buffer Vout { float v_out[]; };

layout(push_constant) uniform Push {
  int width;
  int height;
  int stride;
  float alpha2;
  float omega;
} pc;

int ox, oy;  // image coordinate of region cell (0, 0)

// Region index of the image pixel (x, y) clamped into the image.
int cell(int x, int y) { return (clamp(y, 0, pc.height - 1) - oy) * R + (clamp(x, 0, pc.width - 1) - ox); }

// Updates region cell (rx, ry) reading the pair at `src`, writing the pair at `dst`.
void update(int rx, int ry, int src, int dst, float omega) {
  const int x = ox + rx, y = oy + ry;
  const int c = ry * R + rx;
  const int w = cell(x - 1, y), e = cell(x + 1, y), n = cell(x, y - 1), so = cell(x, y + 1);
  const int nw = cell(x - 1, y - 1), ne = cell(x + 1, y - 1), sw = cell(x - 1, y + 1), se = cell(x + 1, y + 1);
  const int su = src, sv = src + CELLS;
  const float ub = (s[su + w] + s[su + e] + s[su + n] + s[su + so]) / 6.0 +
                   (s[su + nw] + s[su + ne] + s[su + sw] + s[su + se]) / 12.0;
  const float vb = (s[sv + w] + s[sv + e] + s[sv + n] + s[sv + so]) / 6.0 +
                   (s[sv + nw] + s[sv + ne] + s[sv + sw] + s[sv + se]) / 12.0;
  const int o = y * pc.stride + x;
  const float gx = ix[o], gy = iy[o];
  const float t = (gx * ub + gy * vb + it[o]) / (pc.alpha2 + gx * gx + gy * gy);
  const float u_gs = ub - gx * t, v_gs = vb - gy * t;
  if (VARIANT == 0) {
    s[dst + c] = u_gs;
    s[dst + CELLS + c] = v_gs;
  } else {
    s[dst + c] = (1.0 - omega) * s[su + c] + omega * u_gs;
    s[dst + CELLS + c] = (1.0 - omega) * s[sv + c] + omega * v_gs;
  }
}

bool in_image(int rx, int ry) {
  const int x = ox + rx, y = oy + ry;
  return x >= 0 && y >= 0 && x < pc.width && y < pc.height;
}

int edge_distance(int rx, int ry) { return min(min(rx, ry), min(R - 1 - rx, R - 1 - ry)); }

void main() {
  const int threads = int(gl_WorkGroupSize.x * gl_WorkGroupSize.y);
  const int lid = int(gl_LocalInvocationIndex);
  ox = int(gl_WorkGroupID.x) * TILE - HALO;
  oy = int(gl_WorkGroupID.y) * TILE - HALO;

  for (int i = lid; i < CELLS; i += threads) {
    const int rx = i % R, ry = i / R;
    if (in_image(rx, ry)) {
      const int o = (oy + ry) * pc.stride + ox + rx;
      s[i] = u_in[o];
      s[CELLS + i] = v_in[o];
    }
  }
  barrier();

  int cur = 0;  // offset of the current (u, v) pair
  if (VARIANT == 0) {
    for (int k = 0; k < K; ++k) {
      const int nxt = 2 * CELLS - cur;
      for (int i = lid; i < CELLS; i += threads) {
        const int rx = i % R, ry = i / R;
        if (in_image(rx, ry) && edge_distance(rx, ry) >= k + 1) update(rx, ry, cur, nxt, 1.0);
      }
      barrier();
      cur = nxt;
    }
  } else {
    // HALO is even, so region parity is image parity: colour (cx, cy) is the sublattice
    // rx = cx + 2i, ry = cy + 2j of the region.
    const int half_r = R / 2;
    for (int k = 0; k < K; ++k) {
      for (int c = 0; c < 4; ++c) {
        const int step = 4 * k + c;
        for (int i = lid; i < half_r * half_r; i += threads) {
          const int rx = (c & 1) + 2 * (i % half_r), ry = (c >> 1) + 2 * (i / half_r);
          if (in_image(rx, ry) && edge_distance(rx, ry) >= step + 1) update(rx, ry, 0, 0, pc.omega);
        }
        barrier();
      }
    }
  }

  for (int i = lid; i < TILE * TILE; i += threads) {
    const int rx = HALO + i % TILE, ry = HALO + i / TILE;
    if (in_image(rx, ry)) {
      const int o = (oy + ry) * pc.stride + ox + rx;
      u_out[o] = s[cur + ry * R + rx];
      v_out[o] = s[cur + CELLS + ry * R + rx];
    }
  }
}
