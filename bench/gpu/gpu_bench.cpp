// bench/gpu/gpu_bench.cpp - the GPU bundle's benchmark (scripts/gpu-bundle): the kernels-only
// library's public API, no OpenCV, so it runs on a bare GPU machine.
//   daa-gpu-bench --info                          every backend, whether it runs here, its devices
//   daa-gpu-bench [--backends a,b] [--sizes 4,16] [--repeat N] [--json OUT] [--no-k5]
// For each backend and size (megapixels, square u8 frames): the copy bandwidth the API gets
// (upload, download; the faster is the floor bandwidth), then K1-K4 best-of-N times and K5
// with SPEC's defaults against K4 for as many sweeps (one timed call each), each against its
// floor: the bytes the kernel must read and write at that copy bandwidth (--no-k5: K1-K4
// only). Each call returns when its work is done (the backends synchronise), so a call's wall
// time is its time.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "daa/daa.h"

namespace {

double best_seconds(int repeat, const std::function<void()>& f) {
  double best = 1e30;
  for (int i = 0; i < repeat; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

int info() {
  for (const daa::BackendInfo& b : daa::list_backends()) {
    std::printf("%-14s %s%s\n", b.name.c_str(),
                b.available ? "available" : "unavailable: ", b.available ? "" : b.reason.c_str());
    for (const daa::DeviceInfo& d : b.devices)
      std::printf("  %-6s %s | %s | %s\n", d.type.c_str(), d.name.c_str(), d.vendor.c_str(), d.driver.c_str());
  }
  return 0;
}

struct Row {
  std::string backend, device, kernel;
  double megapixels = 0, seconds = 0, floor_seconds = 0;
};

// A noisy sky with a few bright and dark points: K2 finds candidates, K3 fits them.
daa::HostImage test_frame(int side, unsigned seed) {
  daa::HostImage img(daa::PixelType::u8, side, side);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(100.0, 4.0);
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x)
      img.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::clamp(noise(rng), 0.0, 255.0));
  std::uniform_int_distribution<int> at(8, side - 9);
  for (int k = 0; k < 400; ++k) img.at<std::uint8_t>(at(rng), at(rng)) = k % 2 ? 200 : 20;
  return img;
}

void bench_backend(const std::string& name, const std::vector<double>& sizes, int repeat, bool k5,
                   std::vector<Row>& rows) {
  daa::Context ctx = daa::Context::open(name);
  const std::string device = ctx.device().name;
  for (double mp : sizes) {
    const int side = static_cast<int>(std::lround(std::sqrt(mp * 1e6) / 16) * 16);
    const double px = double(side) * side;
    const daa::HostImage host = test_frame(side, 1), host2 = test_frame(side, 2);
    daa::Image frame = ctx.upload(host), frame2 = ctx.upload(host2);
    daa::HostImage back(daa::PixelType::u8, side, side);
    const double up = best_seconds(repeat, [&] { ctx.upload(host, frame); });
    const double down = best_seconds(repeat, [&] { ctx.download(frame, back.view()); });
    const double copy_bw = px / std::min(up, down);  // bytes/s: the faster direction is the floor
    auto add = [&](const char* kernel, double s, double bytes) {
      rows.push_back({name, device, kernel, mp, s, bytes / copy_bw});
    };
    add("upload", up, px);
    add("download", down, px);
    daa::MorphMaps maps = ctx.morph(frame);
    const std::size_t map_bytes = daa::pixel_size(maps.bright.type());
    add("K1 morph", best_seconds(repeat, [&] { ctx.morph(frame, maps.bright, maps.dark); }), px * (1 + 2 * map_bytes));
    std::vector<daa::Candidate> found;
    add("K2 select", best_seconds(repeat, [&] { found = ctx.select(maps.bright, daa::Polarity::bright); }),
        px * map_bytes);
    const daa::FitPlan plan = ctx.make_fit_plan();
    add("K3 fit", best_seconds(repeat, [&] { ctx.fit(frame, found, plan); }), found.size() * 15.0 * 15.0);
    daa::FlowParams flow;
    flow.iterations = 20;
    add("K4 flow x20", best_seconds(std::min(repeat, 3), [&] { ctx.horn_schunck(frame, frame2, flow); }),
        px * (2 + 8) + 20 * px * 8 * 2);
    // K5 with SPEC's defaults on a plan, against K4 for the same sweeps on the finest level
    // alone (issue 14's ratio, bound 1.6). Both floors are K4's 200 sweeps: a lower bound for
    // K5, whose coarse levels and warps add to it. One warm call, then one timed: seconds each.
    if (!k5) {
      std::fprintf(stderr, "daa-gpu-bench: %s at %g MP done (K5 left out)\n", name.c_str(), mp);
      continue;
    }
    const daa::PyramidFlowParams pyramid;
    const int sweeps = pyramid.warps * pyramid.iterations;
    daa::PyramidFlowPlan pyramid_plan = ctx.make_pyramid_flow_plan(daa::PixelType::u8, side, side, pyramid);
    ctx.horn_schunck_pyramid(frame, frame2, pyramid_plan);
    const double sweep_floor = px * (2 + 8) + sweeps * px * 8 * 2;
    add("K5 defaults", best_seconds(1, [&] { ctx.horn_schunck_pyramid(frame, frame2, pyramid_plan); }), sweep_floor);
    flow.iterations = sweeps;
    ctx.horn_schunck(frame, frame2, flow);
    add("K4 x200", best_seconds(1, [&] { ctx.horn_schunck(frame, frame2, flow); }), sweep_floor);
    std::fprintf(stderr, "daa-gpu-bench: %s at %g MP done\n", name.c_str(), mp);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  std::string backends_arg, json_path;
  std::vector<double> sizes = {4, 16};
  int repeat = 5;
  bool k5 = true;
  for (std::size_t i = 0; i < args.size(); ++i) {
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) {
        std::fprintf(stderr, "daa-gpu-bench: %s needs a value\n", args[i].c_str());
        std::exit(2);
      }
      return args[++i];
    };
    if (args[i] == "--info") return info();
    if (args[i] == "--backends") {
      backends_arg = value();
    } else if (args[i] == "--sizes") {
      sizes.clear();
      for (const auto& s : split(value())) sizes.push_back(std::atof(s.c_str()));
    } else if (args[i] == "--repeat") {
      repeat = std::atoi(value().c_str());
    } else if (args[i] == "--json") {
      json_path = value();
    } else if (args[i] == "--no-k5") {
      k5 = false;
    } else {
      std::fprintf(
          stderr,
          "usage: daa-gpu-bench --info | [--backends a,b] [--sizes 4,16] [--repeat N] [--json OUT] [--no-k5]\n");
      return 2;
    }
  }
  if (repeat < 1 || sizes.empty() || std::any_of(sizes.begin(), sizes.end(), [](double s) { return !(s > 0); })) {
    std::fprintf(stderr, "daa-gpu-bench: --repeat must be >= 1 and --sizes positive megapixels\n");
    return 2;
  }
  std::vector<std::string> names = split(backends_arg);
  if (names.empty())
    for (const auto& b : daa::list_backends())
      if (b.available && b.name != "reference") names.push_back(b.name);  // reference: hours at 16 MP
  std::vector<Row> rows;
  int failed = 0;
  for (const auto& n : names) {
    try {
      bench_backend(n, sizes, repeat, k5, rows);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "daa-gpu-bench: %s failed: %s\n", n.c_str(), e.what());
      ++failed;
    }
  }
  std::printf("%-14s %-34s %-12s %6s %12s %12s %8s\n", "backend", "device", "kernel", "MP", "ms", "floor ms", "floor%");
  for (const Row& r : rows)
    std::printf("%-14s %-34.34s %-12s %6g %12.3f %12.3f %8.1f\n", r.backend.c_str(), r.device.c_str(), r.kernel.c_str(),
                r.megapixels, 1e3 * r.seconds, 1e3 * r.floor_seconds, 100 * r.floor_seconds / r.seconds);
  if (!json_path.empty()) {
    std::ofstream out(json_path);
    out << "{\"version\": \"" << daa::version() << "\", \"records\": [\n";
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const Row& r = rows[i];
      out << "  {\"backend\": \"" << r.backend << "\", \"device\": \"" << r.device << "\", \"kernel\": \"" << r.kernel
          << "\", \"megapixels\": " << r.megapixels << ", \"seconds\": " << r.seconds
          << ", \"floor_seconds\": " << r.floor_seconds << "}" << (i + 1 < rows.size() ? ",\n" : "\n");
    }
    out << "]}\n";
  }
  return failed ? 1 : 0;
}
