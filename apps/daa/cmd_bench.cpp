// daa bench: throughput of every kernel on every available backend, with peers and the
// memory-bandwidth floor (the harness lives in bench/, see bench/README.md).
#include <sstream>

#include "cli_util.h"
#include "frame_source.h"
#include "harness.h"
#include "soak.h"

namespace daa::cli {

namespace {
std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

PixelType parse_type(const std::string& t) {
  if (t == "u8") return PixelType::u8;
  if (t == "u16") return PixelType::u16;
  if (t == "f32") return PixelType::f32;
  throw UsageError("--types entry '" + t + "' is not a pixel type (u8, u16, f32)");
}

const char* kBenchUsage =
    "usage: daa bench [OPTIONS]\n"
    "\n"
    "Measures every kernel on every available backend (and the peers: OpenCV, plain loops,\n"
    "Eigen LM, pyoptflow) on synthetic sky frames, with the memory-bandwidth floor, and writes\n"
    "results.json, summary.md and throughput.png.\n"
    "\n"
    "  --kernels LIST      morph,select,fit,flow,pipeline (default: these), and pyramid (K5 beside K4\n"
    "                      with the same sweeps on the finest level; seconds per 16 MP call)\n"
    "  --backends LIST     registry names (default: every available backend)\n"
    "  --sizes LIST        megapixels, 'aircraft' (4872x3248) or WxH (default 4,8,12,16,aircraft)\n"
    "  --types LIST        u8,u16,f32 (default: all)\n"
    "  --iterations LIST   K4 iteration counts (default 10,50,200)\n"
    "  --variants LIST     K4 variants (default jacobi,gauss_seidel)\n"
    "  --peers LIST        opencv,opencv-ocl,loop,eigen,pyoptflow (default: all; 'none' for none)\n"
    "  --repetitions N     exactly N timed runs per measurement (default: until the budget)\n"
    "  --budget SECONDS    time budget per measurement (default 1)\n"
    "  --min-repetitions N with a budget: at least N timed runs (default 3)\n"
    "  --warmup N          untimed runs after the first call (default 1)\n"
    "  --fits N            K3 windows per frame (default 1000)\n"
    "  --stream-frames N   frames of the memory-growth stream check (default 50, 0 = skip)\n"
    "  --python PATH       interpreter for the pyoptflow peer (default: the project's .venv)\n"
    "  --out DIR           output folder (default bench/results/<date>-<host>/)\n"
    "  --append            merge into DIR/results.json (same measurement and backend: replaced)\n"
    "\n"
    "usage: daa bench --soak [--frames N] [--input INPUT] [--backends LIST] [--model M] [--out DIR]\n"
    "\n"
    "The soak: N frames (default 1000) of INPUT (default synth:frames=N,width=320,height=240;\n"
    "any detect INPUT) through FrameStream and through both detectors on every available\n"
    "backend. Checks each stream result against a single-frame run and each detector against\n"
    "a fresh one over the first 50 frames, and fits the slope per frame (from frame 10) of\n"
    "process RSS and device memory (target < 1 KiB/frame); open files and threads must not\n"
    "grow. Writes DIR/results.json (default bench/results/<date>-soak/); exit 1 on a failed check.\n";

int soak(const Args& args, const std::vector<std::string>& argv) {
  bench::SoakOptions opt;
  opt.frames = args.integer("frames", 1000);
  if (opt.frames < 20 || opt.frames > 1000000) throw UsageError("--frames must be in [20, 1000000]");
  opt.input = args.str("input", "synth:frames=" + std::to_string(opt.frames) + ",width=320,height=240");
  if (args.has("backends")) opt.backends = split(args.str("backends", ""));
  opt.model_path = args.str("model", default_model_path());
  std::string command = "daa bench";
  for (const auto& a : argv) command += " " + a;
  opt.command = command;
  opt.out_dir = args.str("out", bench::default_soak_dir());
  FrameSource::open(opt.input);  // a bad INPUT fails here, before any pass
  opt.open_frames = [input = opt.input]() -> bench::FrameReader {
    std::shared_ptr<FrameSource> source = FrameSource::open(input);
    return [source](HostImage& frame) { return source->next(frame); };
  };
  return bench::run_soak(opt) == 0 ? 0 : 1;
}
}  // namespace

int cmd_bench(const std::vector<std::string>& argv) {
  Args args(argv, {{"kernels", true},       {"backends", true},        {"sizes", true},  {"types", true},
                   {"iterations", true},    {"variants", true},        {"peers", true},  {"repetitions", true},
                   {"budget", true},        {"min-repetitions", true}, {"warmup", true}, {"fits", true},
                   {"stream-frames", true}, {"python", true},          {"out", true},    {"append", false},
                   {"soak", false},         {"frames", true},          {"input", true},  {"model", true}},
            kBenchUsage);
  args.expect_positional(0, "no positional arguments");
  if (args.has("soak")) return soak(args, argv);
  for (const char* o : {"frames", "input", "model"})
    if (args.has(o)) throw UsageError(std::string("--") + o + " belongs to --soak");
  bench::Options opt;
  opt.command = "daa bench";
  for (const auto& a : argv) opt.command += " " + a;
  if (args.has("kernels")) {
    opt.kernels = split(args.str("kernels", ""));
    for (const auto& k : opt.kernels)
      if (k != "morph" && k != "select" && k != "fit" && k != "flow" && k != "pyramid" && k != "pipeline")
        throw UsageError("--kernels entry '" + k + "' is not a kernel (morph, select, fit, flow, pyramid, pipeline)");
  }
  if (args.has("backends")) opt.backends = split(args.str("backends", ""));
  for (const auto& s : split(args.str("sizes", "4,8,12,16,aircraft"))) opt.sizes.push_back(bench::parse_size(s));
  if (args.has("types")) {
    opt.types.clear();
    for (const auto& t : split(args.str("types", ""))) opt.types.push_back(parse_type(t));
  }
  if (args.has("iterations")) {
    opt.iterations.clear();
    for (const auto& n : split(args.str("iterations", ""))) {
      const int v = parse_int("--iterations", n);
      if (v < 1 || v > 100000) throw UsageError("--iterations entry " + n + " is outside [1, 100000]");
      opt.iterations.push_back(v);
    }
  }
  if (args.has("variants")) {
    opt.variants.clear();
    for (const auto& v : split(args.str("variants", ""))) opt.variants.push_back(parse_flow_variant(v));
  }
  if (args.has("peers")) {
    opt.peers = split(args.str("peers", ""));
    if (opt.peers.size() == 1 && opt.peers[0] == "none") opt.peers.clear();
    for (const auto& p : opt.peers)
      if (p != "opencv" && p != "opencv-ocl" && p != "loop" && p != "eigen" && p != "pyoptflow")
        throw UsageError("--peers entry '" + p + "' is not a peer (opencv, opencv-ocl, loop, eigen, pyoptflow, none)");
  }
  opt.repetitions = args.integer("repetitions", 0);
  if (opt.repetitions < 0 || opt.repetitions > 100000) throw UsageError("--repetitions must be in [0, 100000]");
  opt.budget_s = args.number("budget", 1.0);
  if (!(opt.budget_s >= 0) || opt.budget_s > 3600) throw UsageError("--budget must be in [0, 3600] seconds");
  opt.min_repetitions = args.integer("min-repetitions", 3);
  if (opt.min_repetitions < 1 || opt.min_repetitions > 100000)
    throw UsageError("--min-repetitions must be in [1, 100000]");
  opt.warmup = args.integer("warmup", 1);
  if (opt.warmup < 0 || opt.warmup > 1000) throw UsageError("--warmup must be in [0, 1000]");
  opt.fits = args.integer("fits", 1000);
  if (opt.fits < 1 || opt.fits > 1000000) throw UsageError("--fits must be in [1, 1000000]");
  opt.stream_frames = args.integer("stream-frames", 50);
  if (opt.stream_frames < 0 || opt.stream_frames > 100000) throw UsageError("--stream-frames must be in [0, 100000]");
  opt.python = args.str("python", bench::default_python());
  opt.out_dir = args.str("out", bench::default_out_dir());
  opt.append = args.has("append");
  bench::run_all(opt);
  return 0;  // error records are results (a backend that throws is reported, not fatal)
}

}  // namespace daa::cli
