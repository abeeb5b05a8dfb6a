#include <HalideBuffer.h>
#include <sys/resource.h>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <thread>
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
#include <ctime>
#include <functional>
static double cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}
using Halide::Runtime::Buffer;
#define DECL(n) extern "C" int n(void*, halide_buffer_t*, int32_t, halide_buffer_t*, halide_buffer_t*);
FUNCS
double load1() {
  double l = -1;
  if (FILE* f = fopen("/proc/loadavg", "r")) {
    if (fscanf(f, "%lf", &l) != 1) l = -1;
    fclose(f);
  }
  return l;
}
int main(int argc, char** argv) {
  const int reps = argc > 1 ? atoi(argv[1]) : 21;
  const int W = 4096, H = 4096;
  std::mt19937 rng(42);
  if (getenv("WARM_MALLOC")) {
    void* p = malloc(24u << 20);
    memset(p, 1, 24u << 20);
    free(p);
  }  // raises glibc's mmap/trim thresholds
  Buffer<float, 2> in(W, H), b0(W, H), d0(W, H), b(W, H), d(W, H);
  in.for_each_value([&](float& v) { v = float(rng() & 0xffff) / 65535.0f; });
  struct V {
    std::string n;
    std::function<int()> f;
    std::vector<double> t;
    std::vector<double> c;
    long flt = 0;
    double sys = 0;
  };
  std::vector<V> vs;
  const void* uc = nullptr;
  size_t bytes = size_t(W) * H * 4 * 3;
  std::vector<unsigned char> A(bytes, 1), B(bytes, 2);
  vs.push_back({"memcpy1",
                [&] {
                  std::memcpy(B.data(), A.data(), bytes);
                  return 0;
                },
                {}});
  vs.push_back({"memcpy2",
                [&] {
                  std::thread t([&] { std::memcpy(B.data(), A.data(), bytes / 2); });
                  std::memcpy(B.data() + bytes / 2, A.data() + bytes / 2, bytes - bytes / 2);
                  t.join();
                  return 0;
                },
                {}});
  REGS
      // correctness vs first kernel
      int first = 2;
  vs[first].f();
  std::memcpy(b0.data(), b.data(), b.size_in_bytes());
  std::memcpy(d0.data(), d.data(), d.size_in_bytes());
  for (size_t k = first + 1; k < vs.size(); ++k) {
    b.fill(-1);
    d.fill(-1);
    if (vs[k].f() != 0) {
      printf("%s failed\n", vs[k].n.c_str());
      continue;
    }
    bool ok = !memcmp(b.data(), b0.data(), b.size_in_bytes()) && !memcmp(d.data(), d0.data(), d.size_in_bytes());
    if (!ok) printf("%s DIFFERS\n", vs[k].n.c_str());
  }
  for (auto& v : vs) v.f();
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
  printf("reps %d, load %.2f -> %.2f\n", reps, l0, load1());
  for (auto& v : vs) {
    auto t = v.t;
    std::sort(t.begin(), t.end());
    auto c = v.c;
    std::sort(c.begin(), c.end());
    printf("%-16s median %7.2f  q1 %7.2f  min %7.2f ms   cpu median %7.2f  faults/call %ld sys ms/call %.1f\n",
           v.n.c_str(), t[t.size() / 2], t[t.size() / 4], t[0], c[c.size() / 2], v.flt / (long)v.t.size(),
           v.sys / v.t.size());
  }
}
