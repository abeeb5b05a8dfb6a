// bench/bandwidth.cpp - the machine's memory bandwidth, measured in the same run: a large
// memcpy (read + write counted: 2 bytes moved per byte copied), one thread and all threads.
// The floor of every kernel is its SPEC floor bytes moved at the all-thread bandwidth.
#include <cstring>
#include <thread>

#include "harness.h"

namespace daa::bench {

namespace {
double copy_gbps(unsigned char* dst, const unsigned char* src, std::size_t bytes, unsigned threads,
                 std::vector<double>& samples) {
  auto once = [&] {
    const auto t0 = clock::now();
    if (threads <= 1) {
      std::memcpy(dst, src, bytes);
    } else {
      std::vector<std::thread> pool;
      const std::size_t chunk = (bytes / threads + 63) & ~std::size_t(63);
      for (unsigned t = 0; t < threads; ++t) {
        const std::size_t begin = std::min(bytes, t * chunk), end = std::min(bytes, begin + chunk);
        pool.emplace_back([=] { std::memcpy(dst + begin, src + begin, end - begin); });
      }
      for (auto& th : pool) th.join();
    }
    return 2.0 * double(bytes) / (ms_since(t0) / 1000.0) / 1e9;
  };
  once();  // page in both buffers
  double best = 0;
  for (int i = 0; i < 7; ++i) {
    const double g = once();
    samples.push_back(g);
    best = std::max(best, g);
  }
  return best;
}
}  // namespace

void bench_bandwidth(Run& run) {
  run.progress("bandwidth: memcpy 256 MiB");
  const std::size_t bytes = std::size_t(256) << 20;  // far beyond any last-level cache
  std::vector<unsigned char> src(bytes, 1), dst(bytes, 0);
  std::vector<double> s1, sn;
  const unsigned n = std::max(1u, std::thread::hardware_concurrency());
  const double one = copy_gbps(dst.data(), src.data(), bytes, 1, s1);
  const double all = copy_gbps(dst.data(), src.data(), bytes, n, sn);
  json bw{{"method", "memcpy of 256 MiB, best of 7, read+write bytes counted"},
          {"bytes", bytes},
          {"single_thread_gbps", one},
          {"all_threads_gbps", all},
          {"threads", n},
          {"single_thread_samples_gbps", s1},
          {"all_threads_samples_gbps", sn}};
  const double floor = std::max(one, all);
  bw["floor_gbps"] = floor;
  run.set_bandwidth(bw, floor);
}

}  // namespace daa::bench
