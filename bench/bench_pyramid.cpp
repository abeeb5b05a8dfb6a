// bench/bench_pyramid.cpp - K5 with SPEC K5's defaults on every backend, beside K4 run for the
// same number of sweeps (warps x iterations) on the finest level alone: what the pyramid and
// its warps cost over K4 (issue 14 bounds K5 at 1.6x that at 16 MP). K5 runs through a plan
// made once, as a video uses it. Floor: K4's per sweep (28 bytes a pixel) over the whole
// pyramid (4/3 of the finest level), plus reading both frames once.
#include "bench_common.h"

namespace daa::bench {

void bench_pyramid(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                   const Frames& frames) {
  const Options& opt = run.options();
  const PyramidFlowParams pp{};
  const int sweeps = pp.warps * pp.iterations;
  const int W = size.width, H = size.height;
  const double px = double(W) * H;
  const json k5_params{{"alpha", pp.alpha},   {"warps", pp.warps},         {"iterations", pp.iterations},
                       {"levels", pp.levels}, {"presmooth", pp.presmooth}, {"variant", to_string(pp.variant)},
                       {"run", "K5"}};
  const json k4_params{{"alpha", pp.alpha},
                       {"iterations", sweeps},
                       {"variant", to_string(pp.variant)},
                       {"run", "K4, K5's sweeps on the finest level alone"}};
  for (const auto& name : ordered_backends(ctxs)) {
    auto& oc = ctxs.at(name);
    const std::string label = name + " " + to_string(type) + " " + size.label;
    if (name == "reference" && px > 1.1e6) {
      Record r = make_record("pyramid", name, size, type, k5_params);
      r.status = "unavailable";
      r.error = "the float64 reference takes minutes per K5 call above 1 Mpixel; it is measured up to 1 Mpixel";
      run.add(r);
      continue;
    }
    // K4 first: K5's record carries the ratio to it.
    double k4_ms = 0;
    Record k4 = make_record("pyramid", name, size, type, k4_params);
    k4.work = px * sweeps / 1e6;
    k4.work_unit = "Mpixel-iteration";
    k4.floor_bytes = px * (2.0 * double(pixel_size(type)) + 28.0 * sweeps);
    measure_backend(run, oc, k4, "pyramid (K4, same sweeps) " + label, [&](Context& ctx, Record& r) {
      MemoryProbe probe(&ctx);
      FlowParams fp;
      fp.alpha = pp.alpha;
      fp.iterations = sweeps;
      fp.variant = pp.variant;
      fp.omega = pp.omega;
      Image i1 = ctx.create_image(type, W, H), i2 = ctx.create_image(type, W, H);
      HostImage hu(PixelType::f32, W, H), hv(PixelType::f32, W, H);
      const Timing t = measure(opt, [&] {
        return timed_flow(ctx, frames, i1, i2, hu, hv, [&](Image& a, Image& b) { return ctx.horn_schunck(a, b, fp); });
      });
      r.timing = t;
      r.first_run = first_run_json(oc, std::nullopt, t.first_call_ms);
      r.memory = probe.finish(bytes_of(hu) + bytes_of(hv));
      k4_ms = t.device.median;
    });
    Record r = make_record("pyramid", name, size, type, k5_params);
    r.work = px * sweeps / 1e6;  // the finest level's sweeps, as K4's record
    r.work_unit = "Mpixel-iteration";
    r.floor_bytes = px * (2.0 * double(pixel_size(type)) + 28.0 * sweeps * 4.0 / 3.0);
    measure_backend(run, oc, r, "pyramid (K5) " + label, [&](Context& ctx, Record& r) {
      MemoryProbe probe(&ctx);
      const auto p0 = clock::now();
      PyramidFlowPlan plan = ctx.make_pyramid_flow_plan(type, W, H, pp);
      const double plan_ms = ms_since(p0);
      Image i1 = ctx.create_image(type, W, H), i2 = ctx.create_image(type, W, H);
      HostImage hu(PixelType::f32, W, H), hv(PixelType::f32, W, H);
      const Timing t = measure(opt, [&] {
        return timed_flow(ctx, frames, i1, i2, hu, hv,
                          [&](Image& a, Image& b) { return ctx.horn_schunck_pyramid(a, b, plan); });
      });
      r.timing = t;
      r.first_run = first_run_json(oc, plan_ms, t.first_call_ms);
      r.memory = probe.finish(bytes_of(hu) + bytes_of(hv));
      r.extra = {{"levels", plan.levels()},
                 {"plan_device_bytes", plan.device_bytes()},
                 {"k4_same_sweeps_device_ms", k4_ms > 0 ? json(k4_ms) : json(nullptr)},
                 {"k5_over_k4", k4_ms > 0 ? json(t.device.median / k4_ms) : json(nullptr)}};
    });
  }
}

}  // namespace daa::bench
