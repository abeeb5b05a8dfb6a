// backends/halide/halide_launchers.cpp - one launcher per kernel of every Halide backend:
// the generated library of the target and pixel type, the buffers as halide_buffer_t, the
// result checked. A CPU library is a multi-target wrapper (AVX-512 / AVX2 / x86-64, chosen
// at run time) on Halide's thread pool; a GPU library runs its stages as kernels on the
// device of its runtime, the buffers' device allocations in and out.
#include <algorithm>
#include <cstring>
#include <utility>

#include "halide_launchers.h"
// Generated into the build folder by backends/halide/CMakeLists.txt: the headers of every
// pipeline (daa_hl_<api>_<kernel>_<type>), from kernels/<kernel>/*_generator.cpp.
#include "daa_halide_pipelines.h"
#if DAA_HALIDE_OPENCL
#include <HalideRuntimeOpenCL.h>
#endif
#if DAA_HALIDE_VULKAN
#include <HalideRuntimeVulkan.h>
#endif
#if DAA_HALIDE_CUDA
#include <HalideRuntimeCuda.h>
#endif

namespace daa::halide {

// ---------------------------------------------------------------- targets

// K5's steps (kernels/pyramid_flow/pyramid_flow_generator.cpp).
struct PyramidSteps {
  decltype(&daa_hl_pf_range_u8) range[3];
  decltype(&daa_hl_pf_normalise_u8) normalise[3];
  decltype(&daa_hl_pf_blur_rows) blur_rows, blur_cols;
  decltype(&daa_hl_pf_reduce) reduce;
  decltype(&daa_hl_pf_prolong) prolong;
  decltype(&daa_hl_pf_gradient) gradient;
  decltype(&daa_hl_pf_warp) warp;
  decltype(&daa_hl_pf_rden) rden;
};

// Every target's libraries come from the same generators with the same parameters, so one
// function type per kernel fits them all; index [t] is the pixel type u8, u16, f32 and [v]
// the K4 variant jacobi, gauss_seidel, sor.
struct Pipelines {
  const char* backend;                           ///< "halide", "halide-opencl", ...
  const halide_device_interface_t* (*device)();  ///< null for the host CPU
  decltype(&daa_hl_morph_u8) morph[3];
  decltype(&daa_hl_select_u8) select[3];
  decltype(&daa_hl_select_runs_u8) select_runs[3];  ///< K2's threshold pass; CPU only (null on a GPU)
  decltype(&daa_hl_hs_derivs_u8) derivs[3];
  decltype(&daa_hl_fit_u8) fit[3];
  decltype(&daa_hl_hs_jacobi_1) iterate_one[3];            ///< one sweep per call, untiled
  decltype(&daa_hl_hs_jacobi_f) iterate_fused[3];          ///< kFusedJacobi / kFusedColour sweeps per call
  decltype(&daa_hl_hs_gauss_seidel_u) iterate_untiled[3];  ///< kUntiledColour full-image sweeps; CPU colour orders only
  PyramidSteps pyramid;                                    ///< K5's steps
};

#define DAA_HL_TYPES(p, k) \
  { &daa_hl_##p##k##_u8, &daa_hl_##p##k##_u16, &daa_hl_##p##k##_f32 }
#define DAA_HL_VARIANTS(p, s) \
  { &daa_hl_##p##hs_jacobi##s, &daa_hl_##p##hs_gauss_seidel##s, &daa_hl_##p##hs_sor##s }
#define DAA_HL_CPU_RUNS DAA_HL_TYPES(, select_runs)
#define DAA_HL_NO_RUNS \
  { nullptr, nullptr, nullptr }
#define DAA_HL_CPU_UNTILED \
  { nullptr, &daa_hl_hs_gauss_seidel_u, &daa_hl_hs_sor_u }
#define DAA_HL_PYRAMID(p)                                                                                           \
  PyramidSteps {                                                                                                    \
    DAA_HL_TYPES(p, pf_range), DAA_HL_TYPES(p, pf_normalise), &daa_hl_##p##pf_blur_rows, &daa_hl_##p##pf_blur_cols, \
        &daa_hl_##p##pf_reduce, &daa_hl_##p##pf_prolong, &daa_hl_##p##pf_gradient, &daa_hl_##p##pf_warp,            \
        &daa_hl_##p##pf_rden                                                                                        \
  }
#define DAA_HL_PIPELINES(name, device, p, runs, untiled)                                                 \
  Pipelines {                                                                                            \
    name, device, DAA_HL_TYPES(p, morph), DAA_HL_TYPES(p, select), runs, DAA_HL_TYPES(p, hs_derivs),     \
        DAA_HL_TYPES(p, fit), DAA_HL_VARIANTS(p, _1), DAA_HL_VARIANTS(p, _f), untiled, DAA_HL_PYRAMID(p) \
  }

const Pipelines* pipelines(Api api) {
  static const Pipelines cpu = DAA_HL_PIPELINES("halide", nullptr, , DAA_HL_CPU_RUNS, DAA_HL_CPU_UNTILED);
#if DAA_HALIDE_OPENCL
  static const Pipelines opencl =
      DAA_HL_PIPELINES("halide-opencl", &halide_opencl_device_interface, opencl_, DAA_HL_NO_RUNS, DAA_HL_NO_RUNS);
#endif
#if DAA_HALIDE_VULKAN
  static const Pipelines vulkan =
      DAA_HL_PIPELINES("halide-vulkan", &halide_vulkan_device_interface, vulkan_, DAA_HL_NO_RUNS, DAA_HL_NO_RUNS);
#endif
#if DAA_HALIDE_CUDA
  static const Pipelines cuda =
      DAA_HL_PIPELINES("halide-cuda", &halide_cuda_device_interface, cuda_, DAA_HL_NO_RUNS, DAA_HL_NO_RUNS);
#endif
  switch (api) {
    case Api::cpu:
      return &cpu;
#if DAA_HALIDE_OPENCL
    case Api::opencl:
      return &opencl;
#endif
#if DAA_HALIDE_VULKAN
    case Api::vulkan:
      return &vulkan;
#endif
#if DAA_HALIDE_CUDA
    case Api::cuda:
      return &cuda;
#endif
    default:
      return nullptr;
  }
}

const halide_device_interface_t* device_interface(const Pipelines& pl) { return pl.device ? pl.device() : nullptr; }

namespace {
int type_index(PixelType t) { return t == PixelType::u8 ? 0 : t == PixelType::u16 ? 1 : 2; }
std::string what(const Pipelines& pl, const char* pipeline) {
  return std::string(pl.backend) + " pipeline " + pipeline;
}
// One pipeline call, a launch for the fault hook (however many kernels it runs), checked.
// The caller takes its inputs' in() first, so that their copies to the device come before it.
template <class Run>
void run_pipeline(const Pipelines& pl, FaultHook* hook, const char* pipeline, Run&& run) {
  Call call;
  check(hooked(hook, detail::FaultKind::launch, halide_error_code_device_run_failed, call, [&] { return run(call); }),
        call, what(pl, pipeline));
}
// A GPU pipeline returns with its kernels queued; a call of this library returns with its
// work done (as the OpenCL and Vulkan backends do), so a kernel's failure is reported by the
// call that launched it and timings measure the kernel, not the enqueue.
void wait_for_device(const Pipelines& pl, const HlBuffer& out, const char* pipeline) {
  if (!pl.device) return;
  Call call;
  check(halide_device_sync(&call, out.in()), call, what(pl, pipeline));
}
}  // namespace

// ---------------------------------------------------------------- K1

void launch_morph(const Pipelines& pl, FaultHook* hook, const HlBuffer& in, HlBuffer& bright, HlBuffer& dark,
                  const MorphParams& p) {
  halide_buffer_t* src = in.in();
  run_pipeline(pl, hook, "morph",
               [&](Call& call) { return pl.morph[type_index(in.type)](&call, src, p.w, bright.out(), dark.out()); });
  wait_for_device(pl, dark, "morph");
}

// ---------------------------------------------------------------- K2

namespace {
// select_runs' run length and vector width (kernels/select/select_generator.cpp: kRun,
// kLanes); maps narrower than a vector take the per-pixel test.
constexpr int kSelectRun = 64;
constexpr int kSelectLanes = 16;
// The sparse path when at most this share of the frame lies in marked runs: beyond it the
// host's window tests cost more than the full per-pixel test of the select pipeline.
constexpr int kSparseShareInverse = 16;

// ParallelFor on Halide's thread pool.
int run_job(void* /*user_context*/, int index, std::uint8_t* closure) {
  (*reinterpret_cast<const std::function<void(int)>*>(closure))(index);
  return 0;
}
void on_thread_pool(int count, const std::function<void(int)>& job) {
  halide_do_par_for(nullptr, run_job, 0, count,
                    reinterpret_cast<std::uint8_t*>(const_cast<std::function<void(int)>*>(&job)));
}
}  // namespace

std::vector<detail::RawCandidate> launch_select(const Pipelines& pl, FaultHook* hook, detail::MemoryCounter& memory,
                                                const HlBuffer& response, const HlBuffer* mask,
                                                const detail::SelectArgs& args) {
  // The mask argument when there is none (16 wide: select_runs reads masks 16 pixels at a time).
  HlBuffer one(memory, PixelType::u8, kSelectLanes, 1, response.device, hook);
  std::memset(one.data, 255, kSelectLanes);
  one.host_written();
  // R is >= 0 for integer maps, so clamping the threshold to [-1, 65535] keeps R > T exact
  // and fits the generator's int32.
  const int thr = static_cast<int>(std::clamp<std::int64_t>(args.threshold_int, -1, 65535));
  // CPU: threshold first. One pass marks the 64-pixel runs of each row where some pixel
  // passes the mask and R > T; where few do (a sky), the host tests the window only there.
  const auto runs_of = pl.select_runs[type_index(response.type)];
  if (runs_of && response.width >= kSelectLanes) {
    HlBuffer runs(memory, PixelType::u8, (response.width + kSelectRun - 1) / kSelectRun, response.height, nullptr,
                  nullptr);
    halide_buffer_t* r = response.in();
    halide_buffer_t* m = (mask ? *mask : one).in();
    run_pipeline(pl, hook, "select_runs", [&](Call& call) {
      return runs_of(&call, r, m, mask != nullptr, thr, args.threshold_f32, runs.out());
    });
    const auto* marks = static_cast<const std::uint8_t*>(runs.data);
    const std::size_t n_runs = static_cast<std::size_t>(runs.width) * runs.height;
    const std::size_t marked = n_runs - static_cast<std::size_t>(std::count(marks, marks + n_runs, 0));
    if (marked * kSparseShareInverse <= n_runs) {
      const ConstImageView map(response.data, response.type, response.width, response.height);
      std::vector<detail::RawCandidate> found = detail::select_in_runs(
          map, mask ? static_cast<const std::uint8_t*>(mask->data) : nullptr, args, marks, kSelectRun);
      detail::spec_order(found, args.max_count);
      return found;
    }
  }
  // The per-pixel test: a map of 1 byte per pixel, a scratch buffer of this call.
  HlBuffer map(memory, PixelType::u8, response.width, response.height, response.device, hook);
  halide_buffer_t* r = response.in();
  halide_buffer_t* m = (mask ? *mask : one).in();
  run_pipeline(pl, hook, "select", [&](Call& call) {
    return pl.select[type_index(response.type)](&call, r, m, mask != nullptr, thr, args.threshold_f32, args.radius,
                                                map.out());
  });
  // The host collects and orders: it reads the map, and R at the marked pixels.
  map.to_host();
  response.to_host();

  std::vector<detail::RawCandidate> found =
      detail::collect_marked(static_cast<const std::uint8_t*>(map.data), response.view(), on_thread_pool);
  detail::spec_order(found, args.max_count);
  return found;
}

// ---------------------------------------------------------------- K3

std::shared_ptr<const FitPlan> make_fit_plan(const detail::FitTemplates& t) {
  auto plan = std::make_shared<FitPlan>();
  plan->templates.assign(t.g.begin(), t.g.end());
  plan->sigmas.assign(t.sigmas.begin(), t.sigmas.end());
  return plan;
}

std::vector<Fit> launch_fit(const Pipelines& pl, FaultHook* hook, const HlBuffer& frame, std::span<const Point> at,
                            const detail::FitTemplates& t, const FitPlan& plan) {
  std::vector<Fit> fits(at.size());
  if (at.empty()) return fits;
  constexpr int kCols = detail::kFitRecordFloats;  // the generator's output column
  const int n = static_cast<int>(at.size());
  const int K = static_cast<int>(plan.sigmas.size());
  // Vulkan: every device allocation a multiple of 64 bytes (WholeAllocation), so the host
  // arrays hold that much (the templates and sigmas copied into such arrays).
  const bool whole = WholeAllocation::needed(frame.device);
  auto room = [whole](std::size_t count, std::size_t elem) {
    return whole ? WholeAllocation::padded(count * elem) / elem : count;
  };
  std::vector<std::int32_t> pts(room(2 * static_cast<std::size_t>(n), sizeof(std::int32_t)));
  for (int k = 0; k < n; ++k) pts[2 * k] = at[k].x, pts[2 * k + 1] = at[k].y;
  std::vector<float> res(room(static_cast<std::size_t>(kCols) * n, sizeof(float)));
  std::vector<float> tpl, sig;
  const float* tpl_data = plan.templates.data();
  const float* sig_data = plan.sigmas.data();
  if (whole) {
    tpl.assign(plan.templates.begin(), plan.templates.end());
    tpl.resize(room(plan.templates.size(), sizeof(float)));
    sig.assign(plan.sigmas.begin(), plan.sigmas.end());
    sig.resize(room(plan.sigmas.size(), sizeof(float)));
    tpl_data = tpl.data();
    sig_data = sig.data();
  }
  // Host buffers, and on a GPU target a device allocation each (freed with these wrappers):
  // the inputs copied there before the pipeline runs, the output left there by it.
  Halide::Runtime::Buffer<std::int32_t, 2> bp(pts.data(), 2, n);
  Halide::Runtime::Buffer<const float, 2> bt(tpl_data, t.span(), K);
  Halide::Runtime::Buffer<const float, 1> bs(sig_data, K);
  Halide::Runtime::Buffer<float, 2> bo(res.data(), kCols, n);
  bp.set_host_dirty();
  bt.set_host_dirty();
  bs.set_host_dirty();
  Call call;
  // Declared after the buffers: they give the device handles back before the buffers go.
  WholeAllocation wp, wt, ws, wo;
  if (frame.device) {
    // Allocated and copied here, not inside the pipeline, so that each allocation and copy is
    // the backend's own (counted by the fault hook, checked as one); on Vulkan through a
    // WholeAllocation each.
    const std::pair<WholeAllocation*, halide_buffer_t*> each[] = {
        {&wp, bp.raw_buffer()}, {&wt, bt.raw_buffer()}, {&ws, bs.raw_buffer()}, {&wo, bo.raw_buffer()}};
    for (const auto& one : each) {
      WholeAllocation& w = *one.first;
      halide_buffer_t* b = one.second;
      const std::string bytes = std::to_string(b->size_in_bytes()) + " bytes";
      check(whole ? w.attach(b, frame.device, call, hook)
                  : hooked(hook, detail::FaultKind::allocation, halide_error_code_device_malloc_failed, call,
                           [&] { return halide_device_malloc(&call, b, frame.device); }),
            call, what(pl, "fit") + " (device allocation of " + bytes + ")");
      if (!b->host_dirty()) continue;  // the output
      check(whole ? w.to_device(call)
                  : hooked(hook, detail::FaultKind::transfer, halide_error_code_copy_to_device_failed, call,
                           [&] { return halide_copy_to_device(&call, b, frame.device); }),
            call, what(pl, "fit") + " (copy to the device, " + bytes + ")");
    }
  }
  halide_buffer_t* src = frame.in();
  run_pipeline(pl, hook, "fit",
               [&](Call& c) { return pl.fit[type_index(frame.type)](&c, src, bp, bt, bs, t.params.r, bo); });
  if (frame.device)
    check(whole ? wo.to_host(call)
                : hooked(hook, detail::FaultKind::transfer, halide_error_code_copy_to_host_failed, call,
                         [&] { return bo.copy_to_host(&call); }),
          call, what(pl, "fit") + " (copy to the host, " + std::to_string(bo.size_in_bytes()) + " bytes)");
  for (int k = 0; k < n; ++k) fits[k] = detail::decode_fit_record(&res[static_cast<std::size_t>(kCols) * k], at[k]);
  return fits;
}

// ---------------------------------------------------------------- K4

namespace {

// Sweeps per call of each fused library (the `fused` of CMakeLists.txt).
constexpr int kFusedJacobi = 8;
constexpr int kFusedColour = 2;
// Untiled colour-order sweeps per call (the `fused` of the _u libraries): a call keeps the
// four colour planes between its sweeps, where single sweeps interleave u, v after each and
// deinterleave them again (EPYC, 2 cores, 640x512: 11 % of the flow detector's frame in the
// interleave alone).
constexpr int kUntiledColour = 4;
// K4Path::automatic on the host CPU: fused tiles from this many pixels. Below it the frame's
// planes stay in cache between full-image passes, and the tiles' edge vectors (clamped,
// scalar loads: most tiles of a small frame touch its edge) cost more than the passes
// save. EPYC, 2 cores, 40 sweeps (bench/results/2026-12-24-k4-small-frames/): 640x512
// jacobi untiled 5.5x faster than tiled, gauss_seidel 2.1x; 2048x2048 tiled 1.4x and 1.6x.
constexpr long long kTiledMinPixels = 1 << 20;

}  // namespace

namespace {

// `p.iterations` sweeps of hs_iterate on (ix, iy, it, rden), ping-ponging between the
// caller's u, v and u2, v2 (a sweep reads its neighbours, so it cannot write in place); an
// odd number of calls ends in the second pair, whose storage then changes places with the
// caller's. K4 and K5's sweeps both run here.
void run_sweeps(const Pipelines& pl, FaultHook* hook, const HlBuffer& ix, const HlBuffer& iy, const HlBuffer& it,
                const HlBuffer& rden, HlBuffer& u, HlBuffer& v, HlBuffer& u2, HlBuffer& v2, const FlowParams& p,
                K4Path path) {
  int variant = 0, per_call = 1;
  switch (p.variant) {
    case FlowVariant::jacobi:
      variant = 0, per_call = kFusedJacobi;
      break;
    case FlowVariant::gauss_seidel:
      variant = 1, per_call = kFusedColour;
      break;
    case FlowVariant::sor:
      variant = 2, per_call = kFusedColour;
      break;
    case FlowVariant::gauss_seidel_lex:  // the host refuses it first (Backend::runs)
      throw Error(ErrorCategory::unsupported, std::string(pl.backend) + " does not run gauss_seidel_lex");
  }
  const auto one = pl.iterate_one[variant], fused = pl.iterate_fused[variant];
  const bool small = static_cast<long long>(u.width) * u.height < kTiledMinPixels;
  const bool untiled = path == K4Path::untiled || (path == K4Path::automatic && !pl.device && small);
  auto multi = fused;  // the library of per_call sweeps
  if (path == K4Path::single) {
    per_call = 1;
  } else if (untiled) {
    multi = pl.iterate_untiled[variant];
    per_call = multi ? kUntiledColour : 1;
  }
  HlBuffer *su = &u, *sv = &v, *du = &u2, *dv = &v2;
  const float omega = static_cast<float>(p.omega);
  int left = p.iterations;
  while (left > 0) {
    const bool use_fused = left >= per_call && per_call > 1;
    halide_buffer_t* in[] = {ix.in(), iy.in(), it.in(), rden.in(), su->in(), sv->in()};
    run_pipeline(pl, hook, "hs_iterate", [&](Call& call) {
      return (use_fused ? multi : one)(&call, in[0], in[1], in[2], in[3], in[4], in[5], omega, du->out(), dv->out());
    });
    left -= use_fused ? per_call : 1;
    std::swap(su, du);
    std::swap(sv, dv);
  }
  if (su != &u) {
    u.swap_storage(*su);
    v.swap_storage(*sv);
  }
  wait_for_device(pl, v, "hs_iterate");
}

// |w|^2 and the mask on the host (SPEC compares in double), from u, v there.
void magnitude_on_host(const HlBuffer& u, const HlBuffer& v, detail::Buffer* magnitude, detail::Buffer* mask,
                       double tau) {
  if (!magnitude && !mask) return;
  u.to_host();
  v.to_host();
  const std::size_t n = static_cast<std::size_t>(u.width) * u.height;
  const float* pu = static_cast<const float*>(u.data);
  const float* pv = static_cast<const float*>(v.data);
  float* mag = magnitude ? static_cast<float*>(hl(*magnitude).data) : nullptr;
  std::uint8_t* m = mask ? static_cast<std::uint8_t*>(hl(*mask).data) : nullptr;
  for (std::size_t k = 0; k < n; ++k) {
    const float m2 = pu[k] * pu[k] + pv[k] * pv[k];
    if (mag) mag[k] = m2;
    if (m) m[k] = m2 > tau ? 255 : 0;  // in double, as the reference compares
  }
  if (mag) hl(*magnitude).host_written();
  if (m) hl(*mask).host_written();
}

}  // namespace

void launch_horn_schunck(const Pipelines& pl, FaultHook* hook, detail::MemoryCounter& memory,
                         std::unique_ptr<FlowScratch>& scratch, const HlBuffer& i1, const HlBuffer& i2, HlBuffer& u,
                         HlBuffer& v, const detail::FlowArgs& args, K4Path path) {
  const FlowParams& p = args.params;
  const int w = u.width, h = u.height;

  // Coefficients once per frame pair.
  if (!scratch || scratch->ix.width != w || scratch->ix.height != h) {
    scratch.reset();
    scratch = std::make_unique<FlowScratch>(memory, w, h, u.device, hook);
  }
  HlBuffer &ix = scratch->ix, &iy = scratch->iy, &it = scratch->it, &rden = scratch->rden;
  halide_buffer_t* f1 = i1.in();
  halide_buffer_t* f2 = i2.in();
  run_pipeline(pl, hook, "hs_derivs", [&](Call& call) {
    return pl.derivs[type_index(i1.type)](&call, f1, f2, static_cast<float>(p.alpha), ix.out(), iy.out(), it.out(),
                                          rden.out());
  });
  run_sweeps(pl, hook, ix, iy, it, rden, u, v, scratch->u2, scratch->v2, p, path);
  magnitude_on_host(u, v, args.magnitude, args.mask, p.tau);
}

// ---------------------------------------------------------------- K5 steps

std::pair<double, double> launch_pyramid_range(const Pipelines& pl, FaultHook* hook, PyramidScratch& scratch,
                                               const HlBuffer& a, const HlBuffer& b) {
  PyramidScratch::Rows& rows = scratch.rows(a.height, a.device, hook);
  halide_buffer_t *fa = a.in(), *fb = b.in();
  run_pipeline(pl, hook, "pf_range", [&](Call& call) {
    return pl.pyramid.range[type_index(a.type)](&call, fa, fb, rows.lo.out(), rows.hi.out());
  });
  rows.lo.to_host();
  rows.hi.to_host();
  const float* lo = static_cast<const float*>(rows.lo.data);
  const float* hi = static_cast<const float*>(rows.hi.data);
  float mn = lo[0], mx = hi[0];
  for (int y = 1; y < a.height; ++y) mn = std::min(mn, lo[y]), mx = std::max(mx, hi[y]);
  // f(I) in double, as the host defines it (raw u8/u16 values are exact in float).
  const double scale = a.type == PixelType::u8 ? 255.0 : a.type == PixelType::u16 ? 65535.0 : 1.0;
  return {mn / scale, mx / scale};
}

void launch_pyramid_normalise(const Pipelines& pl, FaultHook* hook, const HlBuffer& in, HlBuffer& out, double lo,
                              double hi) {
  halide_buffer_t* src = in.in();
  run_pipeline(pl, hook, "pf_normalise", [&](Call& call) {
    return pl.pyramid.normalise[type_index(in.type)](&call, src, static_cast<float>(lo), static_cast<float>(hi - lo),
                                                     out.out());
  });
}

void launch_pyramid_blur(const Pipelines& pl, FaultHook* hook, PyramidScratch& scratch, const HlBuffer& in,
                         HlBuffer& tmp, HlBuffer& out, std::span<const double> weights) {
  HlBuffer& g = scratch.weights(weights, in.device, hook);
  halide_buffer_t *src = in.in(), *gb = g.in();
  run_pipeline(pl, hook, "pf_blur_rows", [&](Call& call) { return pl.pyramid.blur_rows(&call, src, gb, tmp.out()); });
  halide_buffer_t* mid = tmp.in();
  run_pipeline(pl, hook, "pf_blur_cols", [&](Call& call) { return pl.pyramid.blur_cols(&call, mid, gb, out.out()); });
}

void launch_pyramid_reduce(const Pipelines& pl, FaultHook* hook, const HlBuffer& in, HlBuffer& out) {
  halide_buffer_t* src = in.in();
  run_pipeline(pl, hook, "pf_reduce", [&](Call& call) { return pl.pyramid.reduce(&call, src, out.out()); });
}

void launch_pyramid_prolong(const Pipelines& pl, FaultHook* hook, const HlBuffer& coarse, HlBuffer& fine) {
  halide_buffer_t* src = coarse.in();
  run_pipeline(pl, hook, "pf_prolong", [&](Call& call) { return pl.pyramid.prolong(&call, src, fine.out()); });
}

void launch_pyramid_gradient(const Pipelines& pl, FaultHook* hook, const HlBuffer& b, HlBuffer& bx, HlBuffer& by) {
  halide_buffer_t* src = b.in();
  run_pipeline(pl, hook, "pf_gradient",
               [&](Call& call) { return pl.pyramid.gradient(&call, src, bx.out(), by.out()); });
}

void launch_pyramid_warp(const Pipelines& pl, FaultHook* hook, const HlBuffer& a, const HlBuffer& b, const HlBuffer& bx,
                         const HlBuffer& by, const HlBuffer& u, const HlBuffer& v, HlBuffer& ix, HlBuffer& iy,
                         HlBuffer& it) {
  halide_buffer_t* in[] = {a.in(), b.in(), bx.in(), by.in(), u.in(), v.in()};
  run_pipeline(pl, hook, "pf_warp", [&](Call& call) {
    return pl.pyramid.warp(&call, in[0], in[1], in[2], in[3], in[4], in[5], ix.out(), iy.out(), it.out());
  });
}

void launch_pyramid_sweeps(const Pipelines& pl, FaultHook* hook, PyramidScratch& scratch, const HlBuffer& ix,
                           const HlBuffer& iy, const HlBuffer& it, HlBuffer& u, HlBuffer& v, const FlowParams& p,
                           K4Path path) {
  PyramidScratch::Level& s = scratch.level(u.width, u.height, u.device, hook);
  halide_buffer_t *gx = ix.in(), *gy = iy.in();
  run_pipeline(pl, hook, "pf_rden",
               [&](Call& call) { return pl.pyramid.rden(&call, gx, gy, static_cast<float>(p.alpha), s.rden.out()); });
  run_sweeps(pl, hook, ix, iy, it, s.rden, u, v, s.u2, s.v2, p, path);
}

void launch_pyramid_magnitude(const HlBuffer& u, const HlBuffer& v, detail::Buffer* magnitude, detail::Buffer* mask,
                              double tau) {
  magnitude_on_host(u, v, magnitude, mask, tau);
}

// A pyramid has a handful of level sizes and two sets of blur weights; a plan for another
// frame size replaces them all.
PyramidScratch::Level& PyramidScratch::level(int w, int h, const halide_device_interface_t* device, FaultHook* hook) {
  for (auto& l : levels_)
    if (l->rden.width == w && l->rden.height == h) return *l;
  if (levels_.size() >= 32) levels_.clear();
  levels_.push_back(std::make_unique<Level>(memory_, w, h, device, hook));
  return *levels_.back();
}

PyramidScratch::Rows& PyramidScratch::rows(int h, const halide_device_interface_t* device, FaultHook* hook) {
  if (!rows_ || rows_->lo.height != h) {
    rows_.reset();
    rows_ = std::make_unique<Rows>(memory_, h, device, hook);
  }
  return *rows_;
}

HlBuffer& PyramidScratch::weights(std::span<const double> g, const halide_device_interface_t* device, FaultHook* hook) {
  std::vector<float> key(g.begin(), g.end());
  for (auto& [k, buffer] : weights_)
    if (k == key) return *buffer;
  if (weights_.size() >= 8) weights_.clear();
  auto buffer = std::make_unique<HlBuffer>(memory_, PixelType::f32, static_cast<int>(key.size()), 1, device, hook);
  std::copy(key.begin(), key.end(), static_cast<float*>(buffer->data));
  buffer->host_written();  // the first pipeline that reads it copies it to the device
  weights_.emplace_back(std::move(key), std::move(buffer));
  return *weights_.back().second;
}

}  // namespace daa::halide
