// bench/halide_autoschedule/halide_autoschedule_bench.cpp - hand schedules against the
// autoschedulers shipped with Halide 21 (Mullapudi2016, Adams2019; Li2018 targets gradient pipelines,
// Anderson2021 GPUs), same generator,
// same inputs, on this machine. Not the project's benchmark harness (bench/ of the benchmark
// issue): only the comparison issue 5 asks for, plus the memory-bandwidth floor of K1.
//
//   cmake --build build --target halide_autoschedule_bench && build/halide_autoschedule_bench
//
// Prints the median of 7 runs after a warm-up, per kernel and schedule, 4096 x 4096 frames.
#include <HalideBuffer.h>

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "daa_hl_auto_fit_u8_Mullapudi2016.h"
#include "daa_hl_auto_hs_jacobi_8_Adams2019.h"
#include "daa_hl_auto_hs_jacobi_8_Mullapudi2016.h"
#include "daa_hl_auto_morph_f32_Adams2019.h"
#include "daa_hl_auto_morph_f32_Mullapudi2016.h"
#include "daa_hl_auto_morph_u8_Adams2019.h"
#include "daa_hl_auto_morph_u8_Mullapudi2016.h"
#include "daa_hl_auto_select_u8_Adams2019.h"
#include "daa_hl_fit_u8.h"
#include "daa_hl_hs_jacobi_f.h"
#include "daa_hl_morph_f32.h"
#include "daa_hl_morph_u8.h"
#include "daa_hl_select_u8.h"

using Halide::Runtime::Buffer;

namespace {

double median_ms(const std::function<int()>& run) {
  if (run() != 0) return -1;  // warm-up (and a failed pipeline shows as -1)
  std::vector<double> t;
  for (int k = 0; k < 7; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    if (run() != 0) return -1;
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

const char* kNames[] = {"hand", "Mullapudi2016", "Adams2019"};

void row(const char* kernel, const std::vector<double>& ms, const char* unit, double work) {
  std::printf("%-26s", kernel);
  for (double m : ms) {
    if (m >= 0)
      std::printf(" %10.2f ms", m);
    else
      std::printf(" %13s", m == -1 ? "failed" : "n/a");
  }
  std::printf("   (hand: %.3g %s)\n", work / ms[0] / 1e3, unit);
}

}  // namespace

int main() {
  const int W = 4096, H = 4096;
  std::mt19937 rng(42);
  std::printf("Halide hand vs autoschedule, %dx%d, median of 7 (ms)\n%-26s", W, H, "kernel");
  for (const char* n : kNames) std::printf(" %13s", n);
  std::printf("\n");

  // Memory bandwidth floor for K1: read the frame once, write both maps once.
  {
    std::vector<unsigned char> a(size_t(W) * H * 3), b(a.size());
    for (auto& x : a) x = static_cast<unsigned char>(rng());
    const double ms = median_ms([&] {
      std::memcpy(b.data(), a.data(), a.size());
      return 0;
    });
    const double gbs = 2.0 * a.size() / ms / 1e6;  // read + write
    std::printf("memcpy %zu MB: %.2f ms = %.1f GB/s; K1 u8 floor (48 MB moved): %.2f ms, f32: %.2f ms\n",
                a.size() >> 20, ms, gbs, 48e6 / gbs / 1e6, 192e6 / gbs / 1e6);
  }

  Buffer<uint8_t, 2> in8(W, H), b8(W, H), d8(W, H), map(W, H), one(1, 1);
  Buffer<float, 2> inf(W, H), bf(W, H), df(W, H);
  in8.for_each_value([&](uint8_t& v) { v = static_cast<uint8_t>(rng() & 255); });
  inf.for_each_value([&](float& v) { v = float(rng() & 0xffff) / 65535.0f; });
  one(0, 0) = 255;
  const void* uc = nullptr;

  row("K1 morph u8", {median_ms([&] { return daa_hl_morph_u8(uc, in8, 2, b8, d8); }),
                      median_ms([&] { return daa_hl_auto_morph_u8_Mullapudi2016(uc, in8, 2, b8, d8); }),
                      median_ms([&] { return daa_hl_auto_morph_u8_Adams2019(uc, in8, 2, b8, d8); })},
      "Mpixel/s", double(W) * H);
  row("K1 morph f32", {median_ms([&] { return daa_hl_morph_f32(uc, inf, 2, bf, df); }),
                       median_ms([&] { return daa_hl_auto_morph_f32_Mullapudi2016(uc, inf, 2, bf, df); }),
                       median_ms([&] { return daa_hl_auto_morph_f32_Adams2019(uc, inf, 2, bf, df); })},
      "Mpixel/s", double(W) * H);
  row("K2 select map u8 (q=7)",
      {median_ms([&] { return daa_hl_select_u8(uc, b8, one, false, 5, 0.0f, 7, map); }),
       -2.0 /* Mullapudi2016 fails on select (empty error) */,
       median_ms([&] { return daa_hl_auto_select_u8_Adams2019(uc, b8, one, false, 5, 0.0f, 7, map); })},
      "Mpixel/s", double(W) * H);

  Buffer<float, 2> ix(W, H), iy(W, H), it(W, H), rd(W, H), u(W, H), v(W, H), u2(W, H), v2(W, H);
  for (auto* b : {&ix, &iy, &it}) b->for_each_value([&](float& x) { x = float(int(rng() % 2001) - 1000) / 1e4f; });
  rd.for_each_value([&](float& x) { x = 1.0f / (0.0004f + float(rng() % 1000) / 1e4f); });
  u.fill(0.0f);
  v.fill(0.0f);
  row("K4 jacobi, 8 fused sweeps",
      {median_ms([&] { return daa_hl_hs_jacobi_f(uc, ix, iy, it, rd, u, v, 1.0f, u2, v2); }),
       median_ms([&] { return daa_hl_auto_hs_jacobi_8_Mullapudi2016(uc, ix, iy, it, rd, u, v, 1.0f, u2, v2); }),
       median_ms([&] { return daa_hl_auto_hs_jacobi_8_Adams2019(uc, ix, iy, it, rd, u, v, 1.0f, u2, v2); })},
      "Gpixel-it/s", 8.0 * W * H / 1e3);

  // K3: 20000 windows of 15 x 15, grid 15 x 15 (the defaults).
  const int n = 20000, r = 7, K = 15, span = 4 * r + 1;
  Buffer<int32_t, 2> pts(2, n);
  for (int k = 0; k < n; ++k) pts(0, k) = int(rng() % W), pts(1, k) = int(rng() % H);
  Buffer<float, 2> tpl(span, K);
  Buffer<float, 1> sig(K);
  for (int k = 0; k < K; ++k) {
    sig(k) = 0.5f + 0.25f * k;
    for (int t = 0; t < span; ++t) tpl(t, k) = std::exp(-float((t - 2 * r) * (t - 2 * r)) / (2 * sig(k) * sig(k)));
  }
  Buffer<float, 2> out(24, n);
  row("K3 fit, 20000 windows", {median_ms([&] { return daa_hl_fit_u8(uc, in8, pts, tpl, sig, r, out); }),
                                median_ms([&] { return daa_hl_auto_fit_u8_Mullapudi2016(uc, in8, pts, tpl, sig, r, out); }),
                                -2.0 /* Adams2019 rejects fit: data-dependent (unbounded) window reads */},
      "M fits/s", double(n));
  return 0;
}
