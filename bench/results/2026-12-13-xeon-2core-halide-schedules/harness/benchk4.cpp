#include <HalideBuffer.h>
#include <sys/resource.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <functional>
#include <random>
#include <string>
#include <vector>
static long faults() {
  rusage r{};
  getrusage(RUSAGE_SELF, &r);
  return r.ru_minflt;
}
static double sys_ms() {
  rusage r{};
  getrusage(RUSAGE_SELF, &r);
  return r.ru_stime.tv_sec * 1e3 + r.ru_stime.tv_usec / 1e3;
}
using Halide::Runtime::Buffer;
static double cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}
#define DECL(n)                                                                                                     \
  extern "C" int n(void*, halide_buffer_t*, halide_buffer_t*, halide_buffer_t*, halide_buffer_t*, halide_buffer_t*, \
                   halide_buffer_t*, float, halide_buffer_t*, halide_buffer_t*);
FUNCS
DECL(k4_ref1)
double load1() {
  double l = -1;
  if (FILE* f = fopen("/proc/loadavg", "r")) {
    if (fscanf(f, "%lf", &l) != 1) l = -1;
    fclose(f);
  }
  return l;
}
int main(int argc, char** argv) {
  const int reps = argc > 1 ? atoi(argv[1]) : 11;
  const int W = argc > 2 ? atoi(argv[2]) : 4096, H = argc > 3 ? atoi(argv[3]) : 4096;
  std::mt19937 rng(42);
  if (getenv("WARM_MALLOC")) {
    void* p = malloc(24u << 20);
    memset(p, 1, 24u << 20);
    free(p);
  }  // raises glibc's mmap/trim thresholds
  Buffer<float, 2> ix(W, H), iy(W, H), it(W, H), rd(W, H), u(W, H), v(W, H), u2(W, H), v2(W, H), u0(W, H), v0(W, H);
  for (auto* b : {&ix, &iy, &it}) b->for_each_value([&](float& x) { x = float(int(rng() % 2001) - 1000) / 1e4f; });
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) rd(x, y) = 1.0f / (0.0025f + ix(x, y) * ix(x, y) + iy(x, y) * iy(x, y));
  u.for_each_value([&](float& x) { x = float(int(rng() % 2001) - 1000) / 1e3f; });
  v.for_each_value([&](float& x) { x = float(int(rng() % 2001) - 1000) / 1e3f; });
  struct V {
    std::string n;
    std::function<int()> f;
    std::vector<double> t, c;
    long flt = 0;
    double sys = 0;
  };
  std::vector<V> vs;
  REGS vs.push_back({"touch",
                     [&] {
                       float acc = 0;
                       for (auto* b : {&ix, &iy, &it, &rd, &u, &v}) {
                         const float* p = b->data();
                         for (size_t i = 0; i < b->number_of_elements(); i += 16) acc += p[i];
                       }
                       for (auto* b : {&u2, &v2}) {
                         float* p = b->data();
                         for (size_t i = 0; i < b->number_of_elements(); i += 16) p[i] = acc;
                       }
                       return 0;
                     },
                     {},
                     {}});
  {  // reference: the untiled library 8 times
    Buffer<float, 2> a(W, H), b(W, H);
    int rc0 = k4_ref1(nullptr, ix, iy, it, rd, u, v, 1.0f, u0, v0);
    printf("ref rc %d u0(0,0) %g\n", rc0, u0(0, 0));
    for (int k = 1; k < 8; ++k) {
      int rc = k4_ref1(nullptr, ix, iy, it, rd, u0, v0, 1.0f, a, b);
      if (rc) printf("rc %d\n", rc);
      memcpy(u0.data(), a.data(), a.size_in_bytes());
      memcpy(v0.data(), b.data(), b.size_in_bytes());
    }
  }

  for (size_t k = 0; k < vs.size(); ++k) {
    u2.fill(NAN);
    v2.fill(NAN);
    if (vs[k].f() != 0) {
      printf("%s failed\n", vs[k].n.c_str());
      continue;
    }
    double md = 0;
    size_t nd = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        double d = std::max(std::fabs(u2(x, y) - u0(x, y)), std::fabs(v2(x, y) - v0(x, y)));
        if (!(d <= md)) {
          md = std::isnan(d) ? 1e30 : d;
        }
        if (d > 0) ++nd;
      }
    printf("%s: max |diff| %.3g, %zu pixels differ\n", vs[k].n.c_str(), md, nd);
    int shown = 0;
    for (int y = 0; y < H && shown < 6; ++y)
      for (int x = 0; x < W && shown < 6; ++x)
        if (u2(x, y) != u0(x, y) || v2(x, y) != v0(x, y)) {
          printf("   (%d,%d) u %g vs %g\n", x, y, u2(x, y), u0(x, y));
          ++shown;
        }
  }
  if (const char* o = getenv("ONLYV")) {
    auto keep = vs[atoi(o)];
    vs.clear();
    vs.push_back(keep);
  }
  double l0 = load1();
  for (int r = 0; r < reps; ++r)
    for (auto& v : vs) {
      auto t0 = std::chrono::steady_clock::now();
      double c0 = cpu_ms();
      long f0 = faults();
      double s0 = sys_ms();
      v.f();
      v.c.push_back(cpu_ms() - c0);
      v.flt += faults() - f0;
      v.sys += sys_ms() - s0;
      v.t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
  printf("%dx%d reps %d, load %.2f -> %.2f\n", W, H, reps, l0, load1());
  for (auto& v : vs) {
    auto t = v.t;
    std::sort(t.begin(), t.end());
    auto c = v.c;
    std::sort(c.begin(), c.end());
    printf(
        "%-20s median %7.2f  q1 %7.2f  min %7.2f ms  (%.3f Gpix-it/s at median, %.3f at min)  cpu median %7.2f  "
        "faults/call %ld sys ms/call %.1f\n",
        v.n.c_str(), t[t.size() / 2], t[t.size() / 4], t[0], 8.0 * W * H / t[t.size() / 2] / 1e6,
        8.0 * W * H / t[0] / 1e6, c[c.size() / 2], v.flt / (long)v.t.size(), v.sys / v.t.size());
  }
}
