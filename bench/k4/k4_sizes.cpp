// bench/k4/k4_sizes.cpp - K4 time per frame size through the library: 40 sweeps of a
// synthesised pair, best of 3 after one warm-up call, one JSON line per size. Used to pick
// the halide backend's fused-tile threshold (backends/halide/README.md, "K4 temporal blocking").
// usage: k4_sizes BACKEND_SPEC jacobi|gauss_seidel WxH...
#include <daa/daa.h>
#include <daa/synth.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
using namespace daa;
int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: k4_sizes BACKEND_SPEC jacobi|gauss_seidel WxH...\n");
    return 2;
  }
  Context ctx = Context::open(argv[1]);
  const char* variant = argv[2];
  for (int k = 3; k < argc; ++k) {
    std::string s = argv[k];
    int w = std::atoi(s.c_str()), h = std::atoi(s.substr(s.find('x') + 1).c_str());
    SynthConfig sc;
    sc.width = w;
    sc.height = h;
    sc.frames = 2;
    SynthScene scene = synthesize(sc);
    Image i1 = ctx.upload(scene.frames[0]), i2 = ctx.upload(scene.frames[1]);
    FlowParams p;
    p.iterations = 40;
    p.variant = std::string(variant) == "jacobi" ? FlowVariant::jacobi : FlowVariant::gauss_seidel;
    ctx.horn_schunck(i1, i2, p);
    double best = 1e30;
    for (int r = 0; r < 3; ++r) {
      auto t0 = std::chrono::steady_clock::now();
      ctx.horn_schunck(i1, i2, p);
      best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::printf(
        "{\"backend\": \"%s\", \"variant\": \"%s\", \"width\": %d, \"height\": %d, \"sweeps\": 40, \"best_of_3_ms\": "
        "%.2f, \"mpx_it_per_s\": %.1f}\n",
        argv[1], variant, w, h, best * 1e3, double(w) * h * 40 / best / 1e6);
    std::fflush(stdout);
  }
}
