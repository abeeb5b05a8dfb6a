// backends/halide/halide_launchers.cpp - one launcher per kernel of the "halide" backend:
// the generated library of the pixel type, the buffers wrapped as halide_buffer_t, the
// result checked. Each generated function is a multi-target wrapper (AVX-512 / AVX2 /
// x86-64, chosen at run time) and runs on Halide's thread pool.
#include <algorithm>
#include <cstring>

#include "../reference/reference.h"
#include "halide_launchers.h"
// Generated into the build folder by add_halide_library (kernels/<kernel>/*_generator.cpp).
#include "daa_hl_fit_f32.h"
#include "daa_hl_fit_u16.h"
#include "daa_hl_fit_u8.h"
#include "daa_hl_hs_derivs_f32.h"
#include "daa_hl_hs_derivs_u16.h"
#include "daa_hl_hs_derivs_u8.h"
#include "daa_hl_hs_gauss_seidel_1.h"
#include "daa_hl_hs_gauss_seidel_f.h"
#include "daa_hl_hs_jacobi_1.h"
#include "daa_hl_hs_jacobi_f.h"
#include "daa_hl_hs_sor_1.h"
#include "daa_hl_hs_sor_f.h"
#include "daa_hl_morph_f32.h"
#include "daa_hl_morph_u16.h"
#include "daa_hl_morph_u8.h"
#include "daa_hl_select_f32.h"
#include "daa_hl_select_u16.h"
#include "daa_hl_select_u8.h"

namespace daa::halide {

// ---------------------------------------------------------------- K1

void launch_morph(const HostBuffer& in, HostBuffer& bright, HostBuffer& dark, const MorphParams& p) {
  auto i = in.hb(), b = bright.hb(), d = dark.hb();
  auto* fn = in.type == PixelType::u8 ? &daa_hl_morph_u8 : in.type == PixelType::u16 ? &daa_hl_morph_u16 : &daa_hl_morph_f32;
  Call call;
  check(fn(&call, i, p.w, b, d), call, "morph");
}

// ---------------------------------------------------------------- K2

std::vector<detail::RawCandidate> launch_select(detail::MemoryCounter& memory, const HostBuffer& response,
                                                const HostBuffer* mask, const detail::SelectArgs& args) {
  // The map: 1 byte per pixel, a scratch buffer of this call.
  HostBuffer map(memory, PixelType::u8, response.width, response.height);
  HostBuffer one(memory, PixelType::u8, 1, 1);  // the mask argument when there is none
  static_cast<std::uint8_t*>(one.data)[0] = 255;
  // R is >= 0 for integer maps, so clamping the threshold to [-1, 65535] keeps R > T exact
  // and fits the generator's int32.
  const int thr = static_cast<int>(std::clamp<std::int64_t>(args.threshold_int, -1, 65535));
  auto r = response.hb(), m = (mask ? *mask : one).hb(), out = map.hb();
  auto* fn = response.type == PixelType::u8    ? &daa_hl_select_u8
             : response.type == PixelType::u16 ? &daa_hl_select_u16
                                               : &daa_hl_select_f32;
  Call call;
  check(fn(&call, r, m, mask != nullptr, thr, args.threshold_f32, args.radius, out), call, "select");

  // Host side: collect the marked pixels in raster order (8 map bytes at a time: candidates
  // are sparse), then the SPEC order. Collecting in raster order and sorting stably by R
  // descending gives R desc, y, x.
  std::vector<detail::RawCandidate> found;
  const auto* bytes = static_cast<const std::uint8_t*>(map.data);
  const std::size_t n = map.size;
  auto value = [&](std::size_t idx) -> double {
    switch (response.type) {
      case PixelType::u8: return static_cast<const std::uint8_t*>(response.data)[idx];
      case PixelType::u16: return static_cast<const std::uint16_t*>(response.data)[idx];
      case PixelType::f32: return static_cast<const float*>(response.data)[idx];
    }
    return 0.0;
  };
  std::size_t idx = 0;
  for (; idx + 8 <= n; idx += 8) {
    std::uint64_t word;
    std::memcpy(&word, bytes + idx, 8);
    if (!word) continue;
    for (std::size_t k = idx; k < idx + 8; ++k)
      if (bytes[k]) found.push_back({int(k % map.width), int(k / map.width), value(k)});
  }
  for (; idx < n; ++idx)
    if (bytes[idx]) found.push_back({int(idx % map.width), int(idx / map.width), value(idx)});
  std::stable_sort(found.begin(), found.end(),
                   [](const detail::RawCandidate& a, const detail::RawCandidate& b) { return a.response > b.response; });
  if (found.size() > static_cast<std::size_t>(args.max_count)) found.resize(args.max_count);
  return found;
}

// ---------------------------------------------------------------- K3

std::shared_ptr<const FitPlan> make_fit_plan(const detail::FitTemplates& t) {
  auto plan = std::make_shared<FitPlan>();
  plan->templates.assign(t.g.begin(), t.g.end());
  plan->sigmas.assign(t.sigmas.begin(), t.sigmas.end());
  return plan;
}

std::vector<Fit> launch_fit(const HostBuffer& frame, std::span<const Point> at, const detail::FitTemplates& t,
                            const FitPlan& plan) {
  std::vector<Fit> fits(at.size());
  if (at.empty()) return fits;
  constexpr int kCols = 24;  // the generator's output column: descriptor, sse, u0, v0, cell
  const int n = static_cast<int>(at.size());
  std::vector<std::int32_t> pts(2 * static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) pts[2 * k] = at[k].x, pts[2 * k + 1] = at[k].y;
  std::vector<float> res(static_cast<std::size_t>(kCols) * n);
  const int K = static_cast<int>(plan.sigmas.size());
  Halide::Runtime::Buffer<std::int32_t, 2> bp(pts.data(), 2, n);
  Halide::Runtime::Buffer<const float, 2> bt(plan.templates.data(), t.span(), K);
  Halide::Runtime::Buffer<const float, 1> bs(plan.sigmas.data(), K);
  Halide::Runtime::Buffer<float, 2> bo(res.data(), kCols, n);
  auto fr = frame.hb();
  auto* fn = frame.type == PixelType::u8 ? &daa_hl_fit_u8 : frame.type == PixelType::u16 ? &daa_hl_fit_u16 : &daa_hl_fit_f32;
  Call call;
  check(fn(&call, fr, bp, bt, bs, t.params.r, bo), call, "fit");
  for (int k = 0; k < n; ++k) {
    const float* c = &res[static_cast<std::size_t>(kCols) * k];
    Fit& f = fits[k];
    f.x = at[k].x;
    f.y = at[k].y;
    for (int d = 0; d < kDescriptorSize; ++d) f.descriptor[d] = c[d];
    f.sse = c[19];
    f.u0 = static_cast<int>(c[20]);
    f.v0 = static_cast<int>(c[21]);
    f.sigma_x_index = static_cast<int>(c[22]);
    f.sigma_y_index = static_cast<int>(c[23]);
  }
  // Refinement (m > 0) in float64 from the grid cell found here, as on the device backends:
  // near the optimum LM resolves SSE differences below float32's rounding.
  if (t.params.refine > 0) reference::refine_fits(frame.view(), fits, t);
  return fits;
}

// ---------------------------------------------------------------- K4

namespace {

using IterateFn = int (*)(const void*, halide_buffer_t*, halide_buffer_t*, halide_buffer_t*, halide_buffer_t*,
                          halide_buffer_t*, halide_buffer_t*, float, halide_buffer_t*, halide_buffer_t*);

// Sweeps per call of each fused library (the `fused` of CMakeLists.txt).
constexpr int kFusedJacobi = 8;
constexpr int kFusedColour = 2;

}  // namespace

void launch_horn_schunck(detail::MemoryCounter& memory, std::unique_ptr<FlowScratch>& scratch, const HostBuffer& i1,
                         const HostBuffer& i2, HostBuffer& u, HostBuffer& v, const detail::FlowArgs& args,
                         bool untiled) {
  const FlowParams& p = args.params;
  IterateFn one = nullptr, fused = nullptr;
  int per_call = 1;
  switch (p.variant) {
    case FlowVariant::jacobi: one = &daa_hl_hs_jacobi_1, fused = &daa_hl_hs_jacobi_f, per_call = kFusedJacobi; break;
    case FlowVariant::gauss_seidel:
      one = &daa_hl_hs_gauss_seidel_1, fused = &daa_hl_hs_gauss_seidel_f, per_call = kFusedColour;
      break;
    case FlowVariant::sor: one = &daa_hl_hs_sor_1, fused = &daa_hl_hs_sor_f, per_call = kFusedColour; break;
    case FlowVariant::gauss_seidel_lex:
      throw Error(ErrorCategory::unsupported,
                  "variant = gauss_seidel_lex is not available on backend 'halide' (raster-order Gauss-Seidel is "
                  "sequential; it is on backend 'reference' only; use jacobi, gauss_seidel or sor)");
  }
  if (untiled) per_call = 1;
  const int w = u.width, h = u.height;
  Call call;

  // Coefficients once per frame pair.
  if (!scratch || scratch->ix.width != w || scratch->ix.height != h) {
    scratch.reset();
    scratch = std::make_unique<FlowScratch>(memory, w, h);
  }
  HostBuffer &ix = scratch->ix, &iy = scratch->iy, &it = scratch->it, &rden = scratch->rden;
  {
    auto a = i1.hb(), b = i2.hb(), cx = ix.hb(), cy = iy.hb(), ct = it.hb(), cr = rden.hb();
    auto* fn = i1.type == PixelType::u8    ? &daa_hl_hs_derivs_u8
               : i1.type == PixelType::u16 ? &daa_hl_hs_derivs_u16
                                           : &daa_hl_hs_derivs_f32;
    check(fn(&call, a, b, static_cast<float>(p.alpha), cx, cy, ct, cr), call, "hs_derivs");
  }

  // Ping-pong between the caller's u, v and a second pair (a sweep reads its neighbours, so
  // it cannot write in place).
  HostBuffer *su = &u, *sv = &v, *du = &scratch->u2, *dv = &scratch->v2;
  auto bx = ix.hb(), by = iy.hb(), bt = it.hb(), br = rden.hb();
  const float omega = static_cast<float>(p.omega);
  int left = p.iterations;
  while (left > 0) {
    const bool use_fused = left >= per_call && per_call > 1;
    auto a = su->hb(), b = sv->hb(), c = du->hb(), d = dv->hb();
    check((use_fused ? fused : one)(&call, bx, by, bt, br, a, b, omega, c, d), call, "hs_iterate");
    left -= use_fused ? per_call : 1;
    std::swap(su, du);
    std::swap(sv, dv);
  }
  const std::size_t n = static_cast<std::size_t>(w) * h;
  if (su != &u) {
    std::memcpy(u.data, su->data, n * sizeof(float));
    std::memcpy(v.data, sv->data, n * sizeof(float));
  }
  const float* pu = static_cast<const float*>(u.data);
  const float* pv = static_cast<const float*>(v.data);
  float* mag = args.magnitude ? static_cast<float*>(host(*args.magnitude).data) : nullptr;
  std::uint8_t* mask = args.mask ? static_cast<std::uint8_t*>(host(*args.mask).data) : nullptr;
  if (mag || mask)
    for (std::size_t k = 0; k < n; ++k) {
      const float m2 = pu[k] * pu[k] + pv[k] * pv[k];
      if (mag) mag[k] = m2;
      if (mask) mask[k] = m2 > p.tau ? 255 : 0;  // in double, as the reference compares
    }
}

namespace testing {
void call_pipeline_with_bad_argument() {
  install_error_handler();
  detail::MemoryCounter memory;
  HostBuffer in(memory, PixelType::u8, 1, 1), b(memory, PixelType::u8, 1, 1), d(memory, PixelType::u8, 1, 1);
  auto i = in.hb(), ob = b.hb(), od = d.hb();
  Call call;
  check(daa_hl_morph_u8(&call, i, 0, ob, od), call, "morph");  // w = 0: below the generator's minimum 1
}
}  // namespace testing

}  // namespace daa::halide
