// bench/harness.h - the benchmark harness shared by every bench_<kernel>.cpp: options,
// timing (warm-up, repetitions until a budget, median and spread), records, the machine,
// memory probes and the frames every backend and peer measures on.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "daa/daa.h"

namespace daa::bench {

using json = nlohmann::json;

/// One frame size of the run ("4MP" = 4e6 pixels at 4:3, "aircraft" = 4872x3248, "WxH").
struct FrameSize {
  std::string label;
  int width = 0;
  int height = 0;
  double megapixels() const { return double(width) * double(height) / 1e6; }
};
/// Parses "4", "4MP", "aircraft" or "WxH"; throws daa::Error naming the value.
FrameSize parse_size(const std::string& text);

/// What `daa bench` was asked to do.
struct Options {
  std::vector<std::string> kernels{"morph", "select", "fit", "flow", "pipeline"};  ///< also: pyramid (K5)
  std::vector<std::string> backends;                                               ///< empty: every available backend
  std::vector<FrameSize> sizes;  ///< default 4, 8, 12, 16 MP and aircraft
  std::vector<PixelType> types{PixelType::u8, PixelType::u16, PixelType::f32};
  std::vector<int> iterations{10, 50, 200};                                           ///< K4
  std::vector<FlowVariant> variants{FlowVariant::jacobi, FlowVariant::gauss_seidel};  ///< K4
  std::vector<std::string> peers{"opencv", "opencv-ocl", "loop", "eigen", "pyoptflow"};
  int repetitions = 0;      ///< > 0: exactly this many timed runs; 0: until the budget
  double budget_s = 1.0;    ///< time budget per measurement (repetitions == 0)
  int min_repetitions = 3;  ///< with a budget: at least this many
  int warmup = 1;           ///< untimed runs after the first (timed apart) call
  int fits = 1000;          ///< K3 windows per frame
  int stream_frames = 50;   ///< pipeline frames of the memory-growth check (0: skip)
  std::string out_dir;      ///< results.json, summary.md, throughput.png
  std::string python;       ///< interpreter for the pyoptflow peer
  bool append = false;      ///< merge into an existing results.json in out_dir
  std::string command;      ///< the command line, recorded in results.json
};

/// Median and spread of a set of times (milliseconds).
struct Stats {
  int n = 0;
  double median = 0, min = 0, max = 0, p10 = 0, p90 = 0, mad = 0, mean = 0;
};
Stats stats_of(std::vector<double> ms);
json to_json(const Stats& s);

/// One timed repetition, split into phases (ms): what the round trip and the device time are
/// made of. A measure function fills `device_ms` and `round_trip_ms`.
struct Sample {
  double device_ms = 0;
  double round_trip_ms = 0;
};

/// How a measurement ran: the first call apart, warm-up, then repetitions.
struct Timing {
  double first_call_ms = 0;
  Stats device;
  Stats round_trip;
  int repetitions = 0;
  int warmup = 0;
};
/// Runs `once` (first call timed on its own), `opt.warmup` untimed calls, then repetitions
/// (exactly opt.repetitions, or until opt.budget_s has passed, at least opt.min_repetitions).
Timing measure(const Options& opt, const std::function<Sample()>& once);

using clock = std::chrono::steady_clock;
inline double ms_since(clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(clock::now() - t0).count();
}

/// Host memory probes of this process (bytes), from /proc/self/status.
std::size_t vm_rss_bytes();
std::size_t vm_hwm_bytes();

/// The machine this runs on (CPU model and flags, cores, memory, compiler, build type, host,
/// OS, the load average when described).
json machine_description();
/// /proc/loadavg's 1, 5 and 15 minute figures.
json load_average();
/// `git describe --always --dirty` of the source tree the benchmark was built from ("" when it
/// is not a checkout).
std::string commit_of_source();
json device_json(const DeviceInfo& d);

/// One record: every record has every field (null where it does not apply), so consumers
/// and the CI smoke test can rely on the shape. See bench/README.md for the meaning.
struct Record {
  std::string kernel;   ///< morph, select, fit, flow, pyramid, pipeline, stream, backend
  std::string backend;  ///< a registry name, or the peer's name ("opencv-cpu", ...)
  bool peer = false;
  json device = nullptr;  ///< the backend's device; a peer's own description
  std::string type;       ///< u8/u16/f32, "" where none
  std::string size_label;
  int width = 0, height = 0;
  json params = json::object();
  std::string status = "ok";  ///< ok, error, unavailable
  std::string error;
  std::optional<Timing> timing;
  json first_run = nullptr;  ///< {context_open_ms, plan_ms, first_call_ms}
  double work = 0;           ///< units of work per call (Mpixel, Mpixel-iterations, fits)
  std::string work_unit;     ///< "Mpixel", "Mpixel-iteration", "fit", "frame"
  double floor_bytes = 0;    ///< bytes the kernel must move at the least (SPEC)
  json memory = json::object();
  json accuracy = nullptr;
  json extra = nullptr;
  std::optional<double> ratio_to_best;  ///< throughput / best backend's, same measurement
  /// Which measurement a ratio compares against (default: kernel, type, size and params).
  std::string compare;
};
/// The comparison key of a record (its own `compare`, else kernel|type|size|params).
std::string compare_key(const Record& r);

/// Fields every record in results.json has.
const std::vector<std::string>& record_fields();

/// Converts a record; `bandwidth_gbps` turns floor bytes into a fraction of the floor.
json to_json(const Record& r, double bandwidth_gbps, const json& machine);

/// The run's state: options, machine, bandwidth, records, progress.
class Run {
 public:
  explicit Run(Options options);
  const Options& options() const { return opt_; }
  void add(Record r);
  std::vector<Record>& records() { return records_; }
  double bandwidth_gbps() const { return bandwidth_gbps_; }
  void set_bandwidth(json bw, double gbps) {
    bandwidth_ = std::move(bw);
    bandwidth_gbps_ = gbps;
  }
  const json& machine() const { return machine_; }
  const json& bandwidth() const { return bandwidth_; }
  /// One progress line on stderr ("[n] kernel backend type size ... elapsed").
  void progress(const std::string& what);

 private:
  Options opt_;
  json machine_;
  json bandwidth_ = nullptr;
  double bandwidth_gbps_ = 0;
  std::vector<Record> records_;
  clock::time_point start_ = clock::now();
  int steps_ = 0;
};

/// An open context per backend and kernel, timed (context open is a first-run cost).
struct OpenContext {
  std::optional<Context> ctx;
  std::string name;
  double open_ms = 0;
  bool reported_open = false;  ///< the open time goes into the first record only
  std::string error;
};
OpenContext open_context(const std::string& backend);

/// The first-run fields of a record: the context open (first record of a context only), the
/// plan or pipeline creation, and the first call.
json first_run_json(OpenContext& oc, std::optional<double> plan_ms, double first_call_ms);

/// Synthetic frames, made once per size and type. Use daa::synthesize when the library has
/// it; otherwise a quick random sky (smooth gradient, clouds, noise, planted blobs).
struct Frames {
  HostImage frame;  ///< a sky with candidates (K1, K2, pipeline)
  HostImage next;   ///< the next frame, the camera moved (K4)
  /// The same sky with strong sensor noise and 200 targets: a fifth of the top-hat map above
  /// K2's threshold, many local maxima (K2's dense case; K2 and the pipeline run both).
  HostImage textured;
  std::string source;  ///< "synthesize" or "fallback: <why>"
};
Frames make_frames(PixelType type, int width, int height, std::uint64_t seed);

/// Bytes of a host image the harness allocated.
inline std::size_t bytes_of(const HostImage& im) { return im.size_bytes(); }

/// The kernels.
void bench_bandwidth(Run& run);
void bench_morph(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                 const Frames& frames);
void bench_select(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                  const Frames& frames);
void bench_fit(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type);
void bench_flow(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                const Frames& frames);
/// K5 beside K4 with the same sweeps on the finest level (bench_pyramid.cpp); not in the
/// default kernels (a 16 MP K5 call takes seconds to tens of seconds on a CPU).
void bench_pyramid(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                   const Frames& frames);
void bench_pipeline(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                    const Frames& frames);
void bench_stream(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                  const Frames& frames);

/// Fills ratio_to_best for every record from the best backend of the same measurement.
void compute_ratios(std::vector<Record>& records);
/// Writes results.json, summary.md and throughput.png into opt.out_dir; returns the json.
void write_outputs(Run& run);

/// The venv interpreter of this source tree (scripts/bootstrap), or $DAA_BENCH_PYTHON.
std::string default_python();
/// bench/results/<date>-<host>/ of this source tree.
std::string default_out_dir();

/// The whole run (what `daa bench` calls). Returns the number of error records.
int run_all(const Options& options);

/// The backends to measure: the options' list, or every available one.
std::vector<std::string> backends_to_run(const Options& opt, Run& run);

}  // namespace daa::bench
