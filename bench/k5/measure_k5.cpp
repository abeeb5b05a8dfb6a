// bench/k5/measure_k5.cpp - K5 (defaults) against K4 run for the same number of sweeps on the
// finest level alone (warps x iterations), through the library, per backend and frame size.
// Not part of the build (bench/*.cpp only): scripts/measure-k5 compiles it against build/.
//
// usage: measure_k5 BACKEND WIDTH HEIGHT REPETITIONS [CAMERA_SHIFT_PX]
// prints one JSON object: times in ms (device call only: frames uploaded before, flow not
// downloaded), the median of REPETITIONS after one untimed warm-up call each; REPETITIONS 0:
// one timed call each without warm-up, and no one-warp run.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "daa/daa.h"
#include "daa/synth.h"

using namespace daa;

template <class F>
double median_ms(int reps, F&& f) {
  if (reps == 0)
    reps = 1;  // 0: one timed call, no warm-up (long 16 MP runs)
  else
    f();  // warm-up: kernels built, plan buffers touched
  std::vector<double> ms;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: measure_k5 BACKEND WIDTH HEIGHT REPETITIONS [CAMERA_SHIFT_PX]\n");
    return 2;
  }
  const std::string backend = argv[1];
  const int w = std::atoi(argv[2]), h = std::atoi(argv[3]), reps = std::atoi(argv[4]);
  const double shift = argc > 5 ? std::atof(argv[5]) : 5.0;
  SynthConfig sc;
  sc.width = w;
  sc.height = h;
  sc.frames = 2;
  sc.camera_dx = shift;
  sc.camera_dy = -0.4 * shift;
  sc.camera_rotation = 0.002;
  const SynthScene scene = synthesize(sc);
  Context ctx = Context::open(backend);
  const Image i1 = ctx.upload(scene.frames[0]), i2 = ctx.upload(scene.frames[1]);
  const PyramidFlowParams k5;
  PyramidFlowPlan plan = ctx.make_pyramid_flow_plan(i1.type(), w, h, k5);
  const double k5_ms = median_ms(reps, [&] { ctx.horn_schunck_pyramid(i1, i2, plan); });
  FlowParams k4;
  k4.alpha = k5.alpha;
  k4.iterations = k5.warps * k5.iterations;
  k4.variant = k5.variant;
  const double k4_ms = median_ms(reps, [&] { ctx.horn_schunck(i1, i2, k4); });
  // What the warps cost: K5 with one warp of the same total sweeps per level.
  PyramidFlowParams one = k5;
  one.warps = 1;
  one.iterations = k5.warps * k5.iterations;
  double k5_one_ms = -1;  // not measured with REPETITIONS = 0
  if (reps > 0) {
    PyramidFlowPlan plan1 = ctx.make_pyramid_flow_plan(i1.type(), w, h, one);
    k5_one_ms = median_ms(reps, [&] { ctx.horn_schunck_pyramid(i1, i2, plan1); });
  }
  std::printf(
      "{\"backend\": \"%s\", \"device\": \"%s\", \"width\": %d, \"height\": %d, \"type\": \"u8\", \"levels\": %d, "
      "\"repetitions\": %d, \"k5_defaults_ms\": %.1f, \"k4_same_sweeps_ms\": %.1f, \"k5_one_warp_same_sweeps_ms\": "
      "%.1f, \"k5_over_k4\": %.3f, \"plan_device_bytes\": %zu, \"peak_device_bytes\": %zu}\n",
      backend.c_str(), ctx.device().name.c_str(), w, h, plan.levels(), reps, k5_ms, k4_ms, k5_one_ms, k5_ms / k4_ms,
      plan.device_bytes(), ctx.memory_stats().peak);
  return 0;
}
