// bench/halide_autoschedule/halide_autoschedule_bench.cpp - hand schedules against the
// autoschedulers shipped with Halide 21 (Mullapudi2016, Adams2019; Li2018 targets gradient pipelines,
// Anderson2021 GPUs), same generator,
// same inputs, on this machine. Not the project's benchmark harness (bench/ of the benchmark
// issue): only the comparison issue 5 asks for, plus the memory-bandwidth floor of K1.
//
//   cmake --build build --target halide_autoschedule_bench && build/halide_autoschedule_bench [rounds [reps]]
//
// Prints the median of `reps` (default 7) runs after a warm-up, per kernel and schedule, the
// schedules of a row run interleaved (one run of each per repetition), wall time and (in
// brackets) the process CPU time of the same runs: on a shared machine the CPU time is the
// steadier comparison of schedules, the wall time what a caller sees. K1 u8 at 4, 8, 12 and
// 16 MP (4096-wide frames) and K1 f32 at 16 MP with their memory floors measured beside them;
// the other kernels at 16 MP. `rounds` (default 1) repeats the whole table, so a quiet moment shows.
#include <HalideBuffer.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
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

double cpu_now_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) / 1e6;
}

std::vector<double> g_cpu;  // CPU-time medians, in the order of a row's schedules
int g_reps = 7;

// Median wall ms of each function, run interleaved (one run of each per repetition, g_reps
// repetitions after a warm-up of each), so a load change on the shared machine hits every
// schedule of a row alike; the CPU-time medians go to g_cpu. A failed pipeline gives -1,
// a nullptr function -2 (n/a).
std::vector<double> medians_ms(const std::vector<std::function<int()>>& runs) {
  const std::size_t n = runs.size();
  std::vector<bool> ok(n);
  for (std::size_t k = 0; k < n; ++k) ok[k] = runs[k] && runs[k]() == 0;
  std::vector<std::vector<double>> t(n), c(n);
  for (int r = 0; r < g_reps; ++r)
    for (std::size_t k = 0; k < n; ++k) {
      if (!ok[k]) continue;
      const double c0 = cpu_now_ms();
      const auto t0 = std::chrono::steady_clock::now();
      if (runs[k]() != 0) ok[k] = false;
      t[k].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      c[k].push_back(cpu_now_ms() - c0);
    }
  std::vector<double> ms(n);
  for (std::size_t k = 0; k < n; ++k) {
    if (!ok[k]) {
      ms[k] = runs[k] ? -1 : -2;
      continue;
    }
    std::sort(t[k].begin(), t[k].end());
    std::sort(c[k].begin(), c[k].end());
    ms[k] = t[k][t[k].size() / 2];
    g_cpu.push_back(c[k][c[k].size() / 2]);
  }
  return ms;
}

double median_ms(const std::function<int()>& run) { return medians_ms({run})[0]; }

double load1() {
  double l = -1;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &l) != 1) l = -1;
    std::fclose(f);
  }
  return l;
}

const char* kNames[] = {"hand", "Mullapudi2016", "Adams2019"};

void row(const char* kernel, const std::vector<double>& ms, const char* unit, double work) {
  std::printf("%-30s", kernel);
  std::size_t c = 0;
  for (double m : ms) {
    if (m >= 0)
      std::printf(" %8.2f (%6.2f)", m, g_cpu[c++]);
    else
      std::printf(" %17s", m == -1 ? "failed" : "n/a");
  }
  std::printf("   hand: %.3g %s, load %.1f\n", work / ms[0] / 1e3, unit, load1());
  g_cpu.clear();
}

}  // namespace

int main(int argc, char** argv) {
  const int rounds = argc > 1 ? std::max(1, std::atoi(argv[1])) : 1;
  if (argc > 2) g_reps = std::max(1, std::atoi(argv[2]));
  const int W = 4096, H = 4096;
  std::mt19937 rng(42);
  for (int round = 0; round < rounds; ++round) {
    std::printf(
        "Halide hand vs autoschedule, median of %d (interleaved), wall ms (CPU ms), load = 1-min load average\n%-30s",
        g_reps, "kernel");
    for (const char* n : kNames) std::printf(" %17s", n);
    std::printf("\n");

    Buffer<uint8_t, 2> in8(W, H), b8(W, H), d8(W, H), map(W, H), one(1, 1);
    Buffer<float, 2> inf(W, H), bf(W, H), df(W, H);
    in8.for_each_value([&](uint8_t& v) { v = static_cast<uint8_t>(rng() & 255); });
    inf.for_each_value([&](float& v) { v = float(rng() & 0xffff) / 65535.0f; });
    one(0, 0) = 255;
    const void* uc = nullptr;

    // K1 u8 at 4, 8, 12, 16 MP, each next to its memory floor: read the frame once, write both
    // maps once, timed as a memcpy of the same 3 W H bytes (read + write) in the same run.
    for (int mp : {4, 8, 12, 16}) {
      const int h = mp * 1024 * 1024 / W;
      std::vector<unsigned char> a(size_t(W) * h * 3), b(a.size());
      for (auto& x : a) x = static_cast<unsigned char>(rng());
      const double floor_ms = median_ms([&] {
        std::memcpy(b.data(), a.data(), a.size());
        return 0;
      });
      g_cpu.clear();
      std::printf("memcpy %zu MB: %.2f ms = %.1f GB/s (read + write) = the K1 u8 %d MP floor\n", a.size() >> 20,
                  floor_ms, 2.0 * double(a.size()) / floor_ms / 1e6, mp);
      auto i8 = in8.cropped(1, 0, h), bb = b8.cropped(1, 0, h), dd = d8.cropped(1, 0, h);
      const std::string name = "K1 morph u8 " + std::to_string(mp) + " MP";
      std::vector<double> ms = medians_ms({[&] { return daa_hl_morph_u8(uc, i8, 2, bb, dd); },
                                           [&] { return daa_hl_auto_morph_u8_Mullapudi2016(uc, i8, 2, bb, dd); },
                                           [&] { return daa_hl_auto_morph_u8_Adams2019(uc, i8, 2, bb, dd); }});
      std::printf("  hand / floor = %.2f\n", ms[0] / floor_ms);
      row(name.c_str(), ms, "Mpixel/s", double(W) * h);
    }
    {
      // K1 f32's floor: the same memcpy of 3 W H pixels, now 4 bytes each.
      std::vector<unsigned char> a(size_t(W) * H * 3 * sizeof(float)), b(a.size());
      for (auto& x : a) x = static_cast<unsigned char>(rng());
      const double floor_ms = median_ms([&] {
        std::memcpy(b.data(), a.data(), a.size());
        return 0;
      });
      g_cpu.clear();
      std::printf("memcpy %zu MB: %.2f ms = %.1f GB/s (read + write) = the K1 f32 16 MP floor\n", a.size() >> 20,
                  floor_ms, 2.0 * double(a.size()) / floor_ms / 1e6);
      std::vector<double> ms = medians_ms({[&] { return daa_hl_morph_f32(uc, inf, 2, bf, df); },
                                           [&] { return daa_hl_auto_morph_f32_Mullapudi2016(uc, inf, 2, bf, df); },
                                           [&] { return daa_hl_auto_morph_f32_Adams2019(uc, inf, 2, bf, df); }});
      std::printf("  hand / floor = %.2f, Adams2019 / floor = %.2f\n", ms[0] / floor_ms, ms[2] / floor_ms);
      row("K1 morph f32 16 MP", ms, "Mpixel/s", double(W) * H);
    }
    row("K2 select map u8 (q=7)",
        medians_ms({[&] { return daa_hl_select_u8(uc, b8, one, false, 5, 0.0f, 7, map); },
                    nullptr /* Mullapudi2016 fails on select (empty error) */,
                    [&] { return daa_hl_auto_select_u8_Adams2019(uc, b8, one, false, 5, 0.0f, 7, map); }}),
        "Mpixel/s", double(W) * H);

    Buffer<float, 2> ix(W, H), iy(W, H), it(W, H), rd(W, H), u(W, H), v(W, H), u2(W, H), v2(W, H);
    for (auto* b : {&ix, &iy, &it}) b->for_each_value([&](float& x) { x = float(int(rng() % 2001) - 1000) / 1e4f; });
    rd.for_each_value([&](float& x) { x = 1.0f / (0.0004f + float(rng() % 1000) / 1e4f); });
    u.fill(0.0f);
    v.fill(0.0f);
    row("K4 jacobi, 8 fused sweeps",
        medians_ms({[&] { return daa_hl_hs_jacobi_f(uc, ix, iy, it, rd, u, v, 1.0f, u2, v2); },
                    [&] { return daa_hl_auto_hs_jacobi_8_Mullapudi2016(uc, ix, iy, it, rd, u, v, 1.0f, u2, v2); },
                    [&] { return daa_hl_auto_hs_jacobi_8_Adams2019(uc, ix, iy, it, rd, u, v, 1.0f, u2, v2); }}),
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
    row("K3 fit, 20000 windows",
        medians_ms({[&] { return daa_hl_fit_u8(uc, in8, pts, tpl, sig, r, out); },
                    [&] { return daa_hl_auto_fit_u8_Mullapudi2016(uc, in8, pts, tpl, sig, r, out); },
                    nullptr /* Adams2019 rejects fit: data-dependent (unbounded) window reads */}),
        "M fits/s", double(n));
  }
  return 0;
}
