// host/src/pyramid_flow.cpp - K5, coarse-to-fine Horn-Schunck with warping (SPEC K5), once
// for every backend: the host only orders the backend's K5 primitives; every pixel is
// computed on the device.
#include "pyramid_flow.h"

#include "bands.h"

#include <algorithm>
#include <cmath>

namespace daa {

int pyramid_level_count(int width, int height, int levels) {
  // 1 + floor(log2(min / 16)) is the number of k >= 0 with 16 * 2^k <= min (exact in integers).
  const long long side = std::min(width, height);
  int count = 0;
  for (long long t = 16; t <= side; t *= 2) ++count;
  count = std::max(count, 1);
  return levels > 0 ? std::min(count, levels) : count;
}

}  // namespace daa

namespace daa::detail {

std::vector<double> gaussian_weights(double sigma) {
  const int radius = static_cast<int>(std::ceil(3.0 * sigma));
  std::vector<double> w(2 * radius + 1);
  double sum = 0.0;
  for (int t = -radius; t <= radius; ++t) sum += w[t + radius] = std::exp(-t * t / (2.0 * sigma * sigma));
  for (double& x : w) x /= sum;
  return w;
}

std::unique_ptr<PyramidFlowState> make_pyramid_flow_state(Backend& backend, PixelType type, int width, int height,
                                                          const PyramidFlowParams& params) {
  auto s = std::make_unique<PyramidFlowState>();
  s->type = type;
  s->width = width;
  s->height = height;
  s->params = params;
  if (params.presmooth > 0.0) s->presmooth_weights = gaussian_weights(params.presmooth);
  s->level_weights = gaussian_weights(1.0);
  const int count = pyramid_level_count(width, height, params.levels);
  int w = width, h = height;
  for (int l = 0; l < count; ++l) {
    PyramidLevel level;
    level.width = w;
    level.height = h;
    auto make = [&] {
      auto b = backend.allocate(PixelType::f32, w, h);
      s->bytes += b->bytes();
      return b;
    };
    level.a = make();
    level.b = make();
    level.bx = make();
    level.by = make();
    level.ix = make();
    level.iy = make();
    level.it = make();
    if (l > 0) {
      level.u = make();
      level.v = make();
    }
    if (params.variant == FlowVariant::jacobi) {
      level.next_u = make();
      level.next_v = make();
    }
    s->levels.push_back(std::move(level));
    w = (w + 1) / 2;
    h = (h + 1) / 2;
  }
  const PyramidLevel& coarsest = s->levels.back();
  s->zero_coarse = HostImage(PixelType::f32, coarsest.width, coarsest.height);
  return s;
}

void run_pyramid_flow(Backend& backend, PyramidFlowState& s, const Buffer& i1, const Buffer& i2, Buffer& u_out,
                      Buffer& v_out, Buffer* magnitude, Buffer* mask) {
  const int count = static_cast<int>(s.levels.size());
  auto u_of = [&](int l) -> Buffer& { return l == 0 ? u_out : *s.levels[l].u; };
  auto v_of = [&](int l) -> Buffer& { return l == 0 ? v_out : *s.levels[l].v; };

  // Step 1: normalise by the common range; a flat pair has zero flow.
  const auto [lo, hi] = banded_pyramid_range(backend, i1, i2);
  if (!(hi > lo)) {
    const HostImage zero(PixelType::f32, s.width, s.height);
    backend.upload(zero.view(), u_out);
    backend.upload(zero.view(), v_out);
  } else {
    PyramidLevel& top = s.levels[0];
    banded_pyramid_normalise(backend, i1, *top.a, lo, hi);
    banded_pyramid_normalise(backend, i2, *top.b, lo, hi);
    if (!s.presmooth_weights.empty()) {
      banded_pyramid_blur(backend, *top.a, *top.ix, *top.a, s.presmooth_weights);
      banded_pyramid_blur(backend, *top.b, *top.ix, *top.b, s.presmooth_weights);
    }
    // Step 3: blur with sigma = 1 (into the finer level's Iy, free until its warps), reduce.
    for (int l = 1; l < count; ++l) {
      PyramidLevel& fine = s.levels[l - 1];
      PyramidLevel& coarse = s.levels[l];
      banded_pyramid_blur(backend, *fine.a, *fine.ix, *fine.iy, s.level_weights);
      banded_pyramid_reduce(backend, *fine.iy, *coarse.a);
      banded_pyramid_blur(backend, *fine.b, *fine.ix, *fine.iy, s.level_weights);
      banded_pyramid_reduce(backend, *fine.iy, *coarse.b);
    }
    // Steps 4-5: zero flow at the coarsest level, then coarse to fine.
    backend.upload(s.zero_coarse.view(), u_of(count - 1));
    backend.upload(s.zero_coarse.view(), v_of(count - 1));
    FlowParams k4;
    k4.alpha = s.params.alpha;
    k4.iterations = s.params.iterations;
    k4.variant = s.params.variant;
    k4.omega = s.params.omega;
    for (int l = count - 1; l >= 0; --l) {
      PyramidLevel& level = s.levels[l];
      if (l < count - 1) {
        banded_pyramid_prolong(backend, u_of(l + 1), u_of(l));
        banded_pyramid_prolong(backend, v_of(l + 1), v_of(l));
      }
      banded_pyramid_gradient(backend, *level.b, *level.bx, *level.by);
      for (int k = 0; k < s.params.warps; ++k) {
        banded_pyramid_warp(backend, *level.a, *level.b, *level.bx, *level.by, u_of(l), v_of(l), *level.ix, *level.iy,
                            *level.it);
        banded_pyramid_sweeps(backend, *level.ix, *level.iy, *level.it, u_of(l), v_of(l), level.next_u.get(),
                              level.next_v.get(), k4);
      }
    }
  }
  if (magnitude || mask) banded_pyramid_magnitude(backend, u_out, v_out, magnitude, mask, s.params.tau);
}

// ---- the defaults of backend.h: a backend without K5 says so, it never falls back.

namespace {
[[noreturn]] void no_pyramid(const Backend& backend, const char* primitive) {
  throw Error(ErrorCategory::unsupported, "backend '" + backend.name() + "' does not implement K5 (its primitive " +
                                              primitive + " is missing); use reference, opencl, vulkan or halide");
}
}  // namespace

std::pair<double, double> Backend::pyramid_range(const Buffer&, const Buffer&) { no_pyramid(*this, "pyramid_range"); }
void Backend::pyramid_normalise(const Buffer&, Buffer&, double, double) { no_pyramid(*this, "pyramid_normalise"); }
void Backend::pyramid_blur(const Buffer&, Buffer&, Buffer&, std::span<const double>) {
  no_pyramid(*this, "pyramid_blur");
}
void Backend::pyramid_reduce(const Buffer&, Buffer&) { no_pyramid(*this, "pyramid_reduce"); }
void Backend::pyramid_prolong(const Buffer&, Buffer&) { no_pyramid(*this, "pyramid_prolong"); }
void Backend::pyramid_gradient(const Buffer&, Buffer&, Buffer&) { no_pyramid(*this, "pyramid_gradient"); }
void Backend::pyramid_warp(const Buffer&, const Buffer&, const Buffer&, const Buffer&, const Buffer&, const Buffer&,
                           Buffer&, Buffer&, Buffer&) {
  no_pyramid(*this, "pyramid_warp");
}
void Backend::pyramid_sweeps(const Buffer&, const Buffer&, const Buffer&, Buffer&, Buffer&, Buffer*, Buffer*,
                             const FlowParams&) {
  no_pyramid(*this, "pyramid_sweeps");
}
void Backend::pyramid_magnitude(const Buffer&, const Buffer&, Buffer*, Buffer*, double) {
  no_pyramid(*this, "pyramid_magnitude");
}

}  // namespace daa::detail
