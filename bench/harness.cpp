// bench/harness.cpp - timing, statistics, records, machine description, memory probes,
// contexts and frames of the benchmark.
#include "harness.h"

#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <fstream>
#include <iostream>
#include <opencv2/core/version.hpp>
#include <random>
#include <sstream>
#include <thread>

#ifndef DAA_BENCH_BUILD_TYPE
#define DAA_BENCH_BUILD_TYPE "unknown"
#endif

namespace daa::bench {

FrameSize parse_size(const std::string& text) {
  FrameSize s;
  if (text == "aircraft") return {"aircraft", 4872, 3248};
  const auto x = text.find('x');
  try {
    if (x != std::string::npos) {
      std::size_t used = 0;
      s.width = std::stoi(text.substr(0, x), &used);
      if (used != x) throw std::invalid_argument(text);
      s.height = std::stoi(text.substr(x + 1), &used);
      if (used != text.size() - x - 1) throw std::invalid_argument(text);
      s.label = text;
    } else {
      std::string num = text;
      if (num.size() > 2 && (num.substr(num.size() - 2) == "MP" || num.substr(num.size() - 2) == "mp"))
        num = num.substr(0, num.size() - 2);
      std::size_t used = 0;
      const double mp = std::stod(num, &used);
      if (used != num.size() || !(mp > 0) || mp > 1000) throw std::invalid_argument(text);
      // 4:3, the shape of most machine-vision sensors; odd sizes are fine (no tile multiple).
      s.height = static_cast<int>(std::lround(std::sqrt(mp * 1e6 * 3.0 / 4.0)));
      s.width = static_cast<int>(std::lround(mp * 1e6 / s.height));
      std::ostringstream label;
      label << num << "MP";
      s.label = label.str();
    }
  } catch (const std::logic_error&) {
    throw Error(ErrorCategory::invalid_argument,
                "--sizes entry '" + text + "' is not a size (allowed: megapixels in (0, 1000], 'aircraft', or WxH)");
  }
  if (s.width < 1 || s.height < 1 || s.width > 65536 || s.height > 65536)
    throw Error(ErrorCategory::invalid_argument, "--sizes entry '" + text + "' has width or height outside [1, 65536]");
  return s;
}

Stats stats_of(std::vector<double> v) {
  Stats s;
  s.n = static_cast<int>(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto quantile = [&](const std::vector<double>& a, double q) {
    const double pos = q * double(a.size() - 1);
    const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
    const std::size_t hi = std::min(lo + 1, a.size() - 1);
    return a[lo] + (a[hi] - a[lo]) * (pos - double(lo));
  };
  s.min = v.front();
  s.max = v.back();
  s.median = quantile(v, 0.5);
  s.p10 = quantile(v, 0.1);
  s.p90 = quantile(v, 0.9);
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / double(v.size());
  std::vector<double> dev;
  for (double x : v) dev.push_back(std::fabs(x - s.median));
  std::sort(dev.begin(), dev.end());
  s.mad = quantile(dev, 0.5);
  return s;
}

json to_json(const Stats& s) {
  return {{"n", s.n},     {"median", s.median}, {"min", s.min}, {"max", s.max},
          {"p10", s.p10}, {"p90", s.p90},       {"mad", s.mad}, {"mean", s.mean}};
}

Timing measure(const Options& opt, const std::function<Sample()>& once) {
  Timing t;
  t.first_call_ms = once().round_trip_ms;  // the first call pays lazy builds and page faults
  for (int i = 0; i < opt.warmup; ++i) once();
  t.warmup = opt.warmup;
  std::vector<double> dev, rt;
  const auto t0 = clock::now();
  for (;;) {
    const Sample s = once();
    dev.push_back(s.device_ms);
    rt.push_back(s.round_trip_ms);
    const int n = static_cast<int>(dev.size());
    if (opt.repetitions > 0) {
      if (n >= opt.repetitions) break;
    } else if ((n >= opt.min_repetitions && ms_since(t0) >= opt.budget_s * 1000.0) || n >= 1000) {
      break;
    }
  }
  t.repetitions = static_cast<int>(dev.size());
  t.device = stats_of(dev);
  t.round_trip = stats_of(rt);
  return t;
}

namespace {
std::size_t status_field_kb(const std::string& key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.compare(0, key.size(), key) == 0) return std::stoull(line.substr(key.size())) * 1024;
  return 0;
}

std::string first_line_value(const std::string& path, const std::string& key) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.compare(0, key.size(), key) == 0) {
      auto colon = line.find(':');
      if (colon == std::string::npos) continue;
      auto v = line.substr(colon + 1);
      v.erase(0, v.find_first_not_of(" \t"));
      return v;
    }
  }
  return "";
}
}  // namespace

std::size_t vm_rss_bytes() { return status_field_kb("VmRSS:"); }
std::size_t vm_hwm_bytes() { return status_field_kb("VmHWM:"); }

json load_average() {
  std::ifstream in("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  if (!(in >> a >> b >> c)) return nullptr;
  return json::array({a, b, c});
}

std::string commit_of_source() {
  std::string out;
  if (FILE* p = popen("git -C '" DAA_BENCH_SOURCE_DIR "/..' describe --always --dirty --abbrev=40 2>/dev/null", "r")) {
    char buf[128];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    pclose(p);
  }
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

json machine_description() {
  json m;
  m["cpu_model"] = first_line_value("/proc/cpuinfo", "model name");
  std::string flags = first_line_value("/proc/cpuinfo", "flags");  // x86; "Features" on ARM
  m["cpu_flags"] = flags.empty() ? first_line_value("/proc/cpuinfo", "Features") : flags;
  m["load_average"] = load_average();
  m["logical_cores"] = std::thread::hardware_concurrency();
  m["online_cpus"] = sysconf(_SC_NPROCESSORS_ONLN);
  const std::string mem = first_line_value("/proc/meminfo", "MemTotal");
  m["memory_bytes"] = mem.empty() ? 0ull : std::stoull(mem) * 1024ull;
  char host[256] = {0};
  gethostname(host, sizeof host - 1);
  m["hostname"] = host;
  utsname u{};
  if (uname(&u) == 0) m["os"] = std::string(u.sysname) + " " + u.release + " " + u.machine;
#if defined(__clang__)
  m["compiler"] = std::string("clang ") + __clang_version__;
#elif defined(__GNUC__)
  m["compiler"] = std::string("gcc ") + __VERSION__;
#else
  m["compiler"] = "unknown";
#endif
  m["build_type"] = DAA_BENCH_BUILD_TYPE;
  m["daa_version"] = version();
  m["opencv_version"] = CV_VERSION;
  const std::time_t now = std::time(nullptr);
  char date[64];
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  m["date_utc"] = date;
  return m;
}

json device_json(const DeviceInfo& d) {
  return {{"name", d.name}, {"vendor", d.vendor}, {"driver", d.driver}, {"type", d.type}};
}

const std::vector<std::string>& record_fields() {
  static const std::vector<std::string> f{"kernel",
                                          "backend",
                                          "peer",
                                          "device",
                                          "type",
                                          "size",
                                          "width",
                                          "height",
                                          "megapixels",
                                          "params",
                                          "status",
                                          "error",
                                          "repetitions",
                                          "warmup",
                                          "device_ms",
                                          "round_trip_ms",
                                          "first_run",
                                          "work",
                                          "work_unit",
                                          "throughput",
                                          "throughput_unit",
                                          "round_trip_throughput",
                                          "floor_bytes",
                                          "floor_gbps",
                                          "floor_fraction",
                                          "ratio_to_best",
                                          "memory",
                                          "accuracy",
                                          "machine",
                                          "compare_key"};
  return f;
}

json to_json(const Record& r, double bandwidth_gbps, const json& machine) {
  json j;
  j["kernel"] = r.kernel;
  j["backend"] = r.backend;
  j["peer"] = r.peer;
  j["device"] = r.device;
  j["type"] = r.type.empty() ? json(nullptr) : json(r.type);
  j["size"] = r.size_label;
  j["width"] = r.width;
  j["height"] = r.height;
  j["megapixels"] = double(r.width) * double(r.height) / 1e6;
  j["params"] = r.params;
  j["status"] = r.status;
  j["error"] = r.error;
  j["repetitions"] = r.timing ? r.timing->repetitions : 0;
  j["warmup"] = r.timing ? r.timing->warmup : 0;
  j["device_ms"] = r.timing ? to_json(r.timing->device) : json(nullptr);
  j["round_trip_ms"] = r.timing && r.timing->round_trip.n ? to_json(r.timing->round_trip) : json(nullptr);
  j["first_run"] = r.first_run;
  j["work"] = r.work;
  j["work_unit"] = r.work_unit;
  const bool timed = r.timing && r.timing->device.median > 0;
  j["throughput"] = timed ? json(r.work / (r.timing->device.median / 1000.0)) : json(nullptr);
  j["throughput_unit"] = r.work_unit + "/s";
  j["round_trip_throughput"] =
      timed && r.timing->round_trip.median > 0 ? json(r.work / (r.timing->round_trip.median / 1000.0)) : json(nullptr);
  j["floor_bytes"] = r.floor_bytes;
  // The floor: moving floor_bytes at the measured bandwidth. floor_gbps is what the kernel
  // achieved counted in floor bytes; floor_fraction = that / the machine's bandwidth.
  const double gbps = timed ? r.floor_bytes / (r.timing->device.median / 1000.0) / 1e9 : 0.0;
  j["floor_gbps"] = timed && r.floor_bytes > 0 ? json(gbps) : json(nullptr);
  j["floor_fraction"] = timed && r.floor_bytes > 0 && bandwidth_gbps > 0 ? json(gbps / bandwidth_gbps) : json(nullptr);
  j["ratio_to_best"] = r.ratio_to_best ? json(*r.ratio_to_best) : json(nullptr);
  j["memory"] = r.memory;
  j["accuracy"] = r.accuracy;
  j["machine"] = machine;
  if (!r.extra.is_null()) j["extra"] = r.extra;
  return j;
}

Run::Run(Options options) : opt_(std::move(options)), machine_(machine_description()) {}

void Run::add(Record r) { records_.push_back(std::move(r)); }

void Run::progress(const std::string& what) {
  ++steps_;
  const double s = ms_since(start_) / 1000.0;
  std::fprintf(stderr, "daa bench [%3d] %7.1fs  %s\n", steps_, s, what.c_str());
  std::fflush(stderr);
}

OpenContext open_context(const std::string& backend) {
  OpenContext oc;
  oc.name = backend;
  const auto t0 = clock::now();
  try {
    oc.ctx.emplace(Context::open(backend));
  } catch (const std::exception& e) {
    oc.error = e.what();
  }
  oc.open_ms = ms_since(t0);
  return oc;
}

json first_run_json(OpenContext& oc, std::optional<double> plan_ms, double first_call_ms) {
  json j;
  j["context_open_ms"] = oc.reported_open ? json(nullptr) : json(oc.open_ms);
  oc.reported_open = true;
  j["plan_ms"] = plan_ms ? json(*plan_ms) : json(nullptr);
  j["first_call_ms"] = first_call_ms;
  return j;
}

namespace {
// Quick random sky: vertical gradient, a few soft clouds, sensor noise, bright and dark blobs.
void fallback_sky(std::vector<float>& a, std::vector<float>& b, int w, int h, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.004f);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  struct Blob {
    double x, y, s, amp;
  };
  std::vector<Blob> blobs;
  for (int i = 0; i < 40; ++i)
    blobs.push_back({U(rng) * w, U(rng) * h, 0.8 + 2.5 * U(rng), (U(rng) < 0.5 ? -1 : 1) * (0.05 + 0.2 * U(rng))});
  const double dx = 0.6, dy = 0.3;  // camera motion between the two frames, px
  a.resize(std::size_t(w) * h);
  b.resize(a.size());
  for (int pass = 0; pass < 2; ++pass) {
    auto& out = pass ? b : a;
    const double ox = pass ? dx : 0.0, oy = pass ? dy : 0.0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const double X = x - ox, Y = y - oy;
        const double sky = 0.55 + 0.25 * Y / h + 0.05 * std::sin(X * 0.013) * std::cos(Y * 0.011);
        out[std::size_t(y) * w + x] = static_cast<float>(sky) + noise(rng);
      }
    for (const auto& bl : blobs) {
      const int r = static_cast<int>(std::ceil(4 * bl.s));
      for (int y = std::max(0, int(bl.y + oy) - r); y <= std::min(h - 1, int(bl.y + oy) + r); ++y)
        for (int x = std::max(0, int(bl.x + ox) - r); x <= std::min(w - 1, int(bl.x + ox) + r); ++x) {
          const double ex = x - bl.x - ox, ey = y - bl.y - oy;
          out[std::size_t(y) * w + x] +=
              static_cast<float>(bl.amp * std::exp(-(ex * ex + ey * ey) / (2 * bl.s * bl.s)));
        }
    }
  }
}

HostImage quantise(const std::vector<float>& f, PixelType type, int w, int h) {
  HostImage im(type, w, h);
  const double scale = pixel_scale(type);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double v = std::clamp(double(f[std::size_t(y) * w + x]), 0.0, 1.0);
      switch (type) {
        case PixelType::u8:
          im.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::lround(v * scale));
          break;
        case PixelType::u16:
          im.at<std::uint16_t>(x, y) = static_cast<std::uint16_t>(std::lround(v * scale));
          break;
        case PixelType::f32:
          im.at<float>(x, y) = static_cast<float>(v);
          break;
      }
    }
  return im;
}
}  // namespace

Frames make_frames(PixelType type, int width, int height, std::uint64_t seed) {
  Frames f;
  try {
    SynthConfig cfg;
    cfg.width = width;
    cfg.height = height;
    cfg.type = type;
    cfg.seed = seed;
    cfg.frames = 2;
    cfg.camera_dx = 0.6;  // a moving camera gives K4 something to find
    cfg.camera_dy = 0.3;
    cfg.targets = 12;
    auto scene = synthesize(cfg);
    f.frame = std::move(scene.frames.at(0));
    f.next = std::move(scene.frames.at(1));
    cfg.frames = 1;
    cfg.noise = 0.02;
    cfg.targets = 200;
    f.textured = std::move(synthesize(cfg).frames.at(0));
    f.source = "synthesize";
    return f;
  } catch (const std::exception& e) {
    f.source = std::string("fallback: ") + e.what();
  }
  std::vector<float> a, b;
  fallback_sky(a, b, width, height, seed);
  f.frame = quantise(a, type, width, height);
  f.next = quantise(b, type, width, height);
  f.textured = quantise(a, type, width, height);
  return f;
}

}  // namespace daa::bench
