// bench/soak.cpp - `daa bench --soak`: see soak.h. Each pass reads the frames from a fresh
// frame source (so the source is soaked too) and samples, after every frame, the process's
// RSS (/proc/self/statm), the context's device memory (Context::memory_stats), the open
// file descriptors (/proc/self/fd) and the threads (/proc/self/status). Growth is the
// least-squares slope per frame from settle_frames on.
#include "soak.h"

#include <dirent.h>
#include <unistd.h>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <future>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "daa/detect.h"
#include "harness.h"

namespace daa::bench {

namespace {

struct Probe {
  double rss = 0, device = 0, fds = 0, threads = 0;
};

double rss_now() {
  std::ifstream f("/proc/self/statm");
  long long size = 0, resident = 0;
  f >> size >> resident;
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE));
}

double open_fds() {
  int n = 0;
  if (DIR* d = opendir("/proc/self/fd")) {
    while (const dirent* e = readdir(d)) n += e->d_name[0] != '.';
    closedir(d);
  }
  return n - 1;  // the descriptor of the listing itself
}

double threads_now() {
  std::ifstream f("/proc/self/status");
  for (std::string line; std::getline(f, line);)
    if (line.rfind("Threads:", 0) == 0) return std::stod(line.substr(8));
  return 0;
}

Probe sample(const Context& ctx) {
  return {rss_now(), static_cast<double>(ctx.memory_stats().current), open_fds(), threads_now()};
}

// Least-squares slope of y over the frame index, from `from` on (0 when too few points).
double slope(const std::vector<Probe>& s, double Probe::*field, int from) {
  const int n = static_cast<int>(s.size()) - from;
  if (n < 2) return 0;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (int i = from; i < static_cast<int>(s.size()); ++i) {
    const double x = i, y = s[i].*field;
    sx += x, sy += y, sxx += x * x, sxy += x * y;
  }
  const double d = n * sxx - sx * sx;
  return d == 0 ? 0 : (n * sxy - sx * sy) / d;
}

bool same_fit(const Fit& a, const Fit& b) {
  return a.x == b.x && a.y == b.y && std::memcmp(a.descriptor.data(), b.descriptor.data(), sizeof a.descriptor) == 0 &&
         std::memcmp(&a.sse, &b.sse, sizeof a.sse) == 0 && a.u0 == b.u0 && a.v0 == b.v0 &&
         a.sigma_x_index == b.sigma_x_index && a.sigma_y_index == b.sigma_y_index;
}

bool same_result(const FrameResult& a, const FrameResult& b) {
  if (a.candidates != b.candidates || a.fits.size() != b.fits.size()) return false;
  for (std::size_t i = 0; i < a.fits.size(); ++i)
    if (!same_fit(a.fits[i], b.fits[i])) return false;
  return true;
}

// A detections line without its timing ("ms"), for comparing two runs.
std::string without_time(const FrameDetections& f) {
  nlohmann::json j = nlohmann::json::parse(detections_json_line(f));
  j.erase("ms");
  return j.dump();
}

struct Pass {
  std::string name;
  int frames = 0;
  long long mismatches = 0;  // frames whose result differs from the single-frame run / replay
  int compared = 0;
  std::vector<Probe> samples;
  double seconds = 0;
};

// FrameStream, two frames in flight; every result is compared with FramePipeline::run of
// the same frame on a second context of the same backend (the single-frame run; a second
// context because a stream may still be using the first one).
Pass stream_pass(Context& ctx, const std::string& backend, const SoakOptions& opt) {
  Pass p{"stream"};
  FrameReader read = opt.open_frames();
  HostImage first;
  if (!read(first)) throw Error(ErrorCategory::io, "soak input '" + opt.input + "' holds no frame");
  PipelineConfig cfg;
  cfg.width = first.width();
  cfg.height = first.height();
  cfg.type = first.type();
  Context single_ctx = Context::open(backend);
  FramePipeline streamed = ctx.make_pipeline(cfg), single = single_ctx.make_pipeline(cfg);
  const auto t0 = clock::now();
  {
    FrameStream stream(streamed);
    struct InFlight {
      HostImage frame;
      std::future<FrameResult> result;
    };
    std::deque<InFlight> pending;
    auto complete_one = [&] {
      InFlight f = std::move(pending.front());
      pending.pop_front();
      const FrameResult got = f.result.get();
      p.mismatches += !same_result(got, single.run(f.frame.view()));
      ++p.compared;
      p.samples.push_back(sample(ctx));
    };
    HostImage frame = std::move(first);
    for (bool more = true; more && p.frames < opt.frames; ++p.frames) {
      pending.push_back({std::move(frame), {}});
      pending.back().result = stream.submit(pending.back().frame.view());
      if (pending.size() == 2) complete_one();
      more = p.frames + 1 < opt.frames && read(frame);
    }
    while (!pending.empty()) complete_one();
    stream.finish();
  }
  p.seconds = std::chrono::duration<double>(clock::now() - t0).count();
  return p;
}

// A detector over every frame; then the first replay_frames frames again on a fresh
// detector, whose output must equal the long run's.
template <typename Make>
Pass detector_pass(const std::string& name, Context& ctx, const SoakOptions& opt, Make make) {
  Pass p{name};
  std::vector<std::string> first_lines;
  const auto t0 = clock::now();
  {
    auto det = make();
    FrameReader read = opt.open_frames();
    HostImage frame;
    while (p.frames < opt.frames && read(frame)) {
      const FrameDetections f = det->process(frame.view());
      if (p.frames < opt.replay_frames) first_lines.push_back(without_time(f));
      ++p.frames;
      p.samples.push_back(sample(ctx));
    }
  }
  p.seconds = std::chrono::duration<double>(clock::now() - t0).count();
  auto det = make();
  FrameReader read = opt.open_frames();
  HostImage frame;
  for (const std::string& line : first_lines) {
    if (!read(frame)) break;
    p.mismatches += without_time(det->process(frame.view())) != line;
    ++p.compared;
  }
  return p;
}

std::string first_line_of(const std::string& path, const std::string& key) {
  std::ifstream f(path);
  for (std::string line; std::getline(f, line);)
    if (line.rfind(key, 0) == 0) {
      const auto colon = line.find(':');
      return colon == std::string::npos ? "" : line.substr(line.find_first_not_of(" \t", colon + 1));
    }
  return "";
}

std::string read_all(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  std::string text = s.str();
  while (!text.empty() && text.back() == '\n') text.pop_back();
  return text;
}

}  // namespace

std::string default_soak_dir() {
  const std::string date = machine_description().value("date_utc", std::string("unknown")).substr(0, 10);
  return std::string(DAA_BENCH_SOURCE_DIR) + "/results/" + date + "-soak";
}

int run_soak(const SoakOptions& opt) {
  nlohmann::json results;
  results["kind"] = "soak";
  results["command"] = opt.command;
  results["input"] = opt.input;
  results["commit"] = commit_of_source();
  results["machine"] = machine_description();
  results["machine"]["cpu_flags"] = first_line_of("/proc/cpuinfo", "flags");
  results["build_flags"] = DAA_BENCH_CXX_FLAGS;
  results["load_average_start"] = read_all("/proc/loadavg");
  results["frames"] = opt.frames;
  results["settle_frames"] = opt.settle_frames;
  results["target_slope_bytes_per_frame"] = 1024;
  results["passes"] = nlohmann::json::array();
  std::vector<std::string> names = opt.backends;
  if (names.empty())
    for (const BackendInfo& b : list_backends())
      if (b.available) names.push_back(b.name);
  int failed = 0;
  for (const std::string& backend : names) {
    std::vector<Pass> passes;
    nlohmann::json error = nullptr;
    try {
      Context ctx = Context::open(backend);
      passes.push_back(stream_pass(ctx, backend, opt));
      std::cerr << "daa bench --soak: " << backend << " stream done\n";
      passes.push_back(detector_pass("cascade", ctx, opt, [&] {
        CascadeModel m;
        if (!opt.model_path.empty() && opt.model_path != "none") m = CascadeModel::load(opt.model_path);
        return std::make_unique<CascadeDetector>(ctx, std::move(m));
      }));
      std::cerr << "daa bench --soak: " << backend << " cascade done\n";
      passes.push_back(detector_pass("flow", ctx, opt, [&] { return std::make_unique<FlowDetector>(ctx); }));
      std::cerr << "daa bench --soak: " << backend << " flow done\n";
    } catch (const Error& e) {
      error = e.what();
      ++failed;
      std::cerr << "daa bench --soak: " << backend << ": " << e.what() << "\n";
    }
    for (const Pass& p : passes) {
      const int from = std::min(opt.settle_frames, static_cast<int>(p.samples.size()));
      const double rss_slope = slope(p.samples, &Probe::rss, from);
      const double dev_slope = slope(p.samples, &Probe::device, from);
      const Probe& a = p.samples.at(from < static_cast<int>(p.samples.size()) ? from : 0);
      const Probe& z = p.samples.back();
      const bool ok =
          p.mismatches == 0 && rss_slope < 1024 && dev_slope < 1024 && z.fds <= a.fds && z.threads <= a.threads;
      failed += !ok;
      results["passes"].push_back({{"backend", backend},
                                   {"pass", p.name},
                                   {"frames", p.frames},
                                   {"seconds", p.seconds},
                                   {"compared_frames", p.compared},
                                   {"mismatched_frames", p.mismatches},
                                   {"rss_slope_bytes_per_frame", rss_slope},
                                   {"device_slope_bytes_per_frame", dev_slope},
                                   {"rss_bytes_at_settle", a.rss},
                                   {"rss_bytes_last", z.rss},
                                   {"device_bytes_at_settle", a.device},
                                   {"device_bytes_last", z.device},
                                   {"open_files_at_settle", a.fds},
                                   {"open_files_last", z.fds},
                                   {"threads_at_settle", a.threads},
                                   {"threads_last", z.threads},
                                   {"ok", ok}});
      std::printf(
          "soak %-14s %-8s %5d frames %7.1f s: %d/%d identical, RSS %+.1f B/frame, device %+.1f B/frame, "
          "files %g->%g, threads %g->%g%s\n",
          backend.c_str(), p.name.c_str(), p.frames, p.seconds, p.compared - static_cast<int>(p.mismatches), p.compared,
          rss_slope, dev_slope, a.fds, z.fds, a.threads, z.threads, ok ? "" : "  FAILED");
    }
    if (!error.is_null()) results["passes"].push_back({{"backend", backend}, {"error", error}, {"ok", false}});
  }
  results["load_average_end"] = read_all("/proc/loadavg");
  results["failed_passes"] = failed;
  std::filesystem::create_directories(opt.out_dir);
  const std::string path = (std::filesystem::path(opt.out_dir) / "results.json").string();
  std::ofstream(path) << results.dump(1) << "\n";
  std::printf("soak: %s (%d failed)\n", path.c_str(), failed);
  return failed;
}

}  // namespace daa::bench
