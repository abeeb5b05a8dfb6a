// daa detect --method cascade|flow [--backend B] INPUT -o detections.jsonl [--annotate OUT]
// daa detect --method M --manifest LIST.txt [--shard i/n] -o OUTDIR (corpus runs, resumable)
// One JSON line per frame, written and flushed as each frame completes, so an error
// mid-stream keeps every line already written.
#include <unistd.h>
#include <algorithm>
#include <array>
#include <chrono>
#include <climits>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cli_util.h"
#include "frame_source.h"

namespace daa::cli {

const char* kDetectorOptionsHelp =
    "cascade options:\n"
    "  --model M        stage 2 model (default: the sensor's; 'none': stage 2 keeps all)\n"
    "  --sensor S       synthetic (models/default.json), visible or ir (models/S.json); default\n"
    "                   from the input: synth: scenes synthetic, colour frames visible, grey ir\n"
    "  --threshold T    K2 threshold in f(I) units (0.02)     --max N  candidates per polarity (200)\n"
    "  --w W            K1 half-window (2)                    --radius Q  K2 suppression radius (7)\n"
    "  --p-min L        stage 2 keeps LLR >= L (0)            --min-track N  stage 3 track length (10)\n"
    "  --dead-pixels F  JSON list of [x, y] known dead pixels\n"
    "  --moving-frames N  stage 3: the longest window a slow track must move in to be declared (20)\n"
    "  --scales N       scale pyramid: stage 1 on N levels, each reduced 2x (1: the frame alone;\n"
    "                   default: what the model was trained with, else 1)\n"
    "  --no-camera-motion  stage 3 without the camera's motion (the frame's global shift by\n"
    "                   phase correlation, default on): the paper's tracker in image pixels\n"
    "flow options:\n"
    "  --flow F         pyramid: K5 carries the background motion (default); single: K4 on\n"
    "                   the previous frame pre-warped on the host by the last background fit\n"
    "  --residual R     residual motion threshold, px/frame (0.6)\n"
    "  --residual-core C  a blob's peak residual must reach C, px/frame (K5 1.0, K4 = R)\n"
    "  --max-elongation E  blobs longer than E times their width are dropped (3; 0: any shape)\n"
    "  --halo-ratio H   a blob near one H times stronger, moving its way, is its halo (4; 0: off)\n"
    "  --downscale S    flow on frames reduced by 1, 2 or 4 (1)\n"
    "  --iterations N   sweeps: K5 per warp (40), K4 (60)     --alpha A  smoothness: K5 0.0275, K4 0.02\n"
    "  --warps W        K5 warps per level (5)                --levels L  K5 pyramid levels (0: all)\n"
    "  --grid G         background fit: one sample per G x G cell (16)\n"
    "  --sample-gradient T  ...where the gradient exceeds T, f(I)/px (K5 0.008, K4 0.02)\n"
    "  --persist N      frames of the last 5 (3)\n"
    "  --below-horizon  also report (stage 1) objects below the horizon\n"
    "both:\n"
    "  --motion M.jsonl each frame's background motion, a 2x3 row-major map (flow: the fit;\n"
    "                   cascade: the camera's shift) and, on a synth: INPUT, its largest error\n"
    "                   over the frame against the true camera motion, px\n"
    "  --no-horizon     no horizon mask                       --margin M  rows above the horizon masked (8; flow 6)\n"
    "  --skyline-rise F the ground rises above the horizon's line by up to F of the height\n"
    "                   (hills, tree lines), strip by strip (0: the line only, default; 0.15)\n";

void add_detector_options(std::map<std::string, bool>& spec) {
  for (const char* o :
       {"model",           "threshold",      "max",           "w",         "radius",     "p-min",
        "min-track",       "dead-pixels",    "residual",      "downscale", "iterations", "alpha",
        "persist",         "margin",         "flow",          "warps",     "levels",     "motion",
        "sample-gradient", "grid",           "residual-core", "scales",    "sensor",     "moving-frames",
        "skyline-rise",    "max-elongation", "halo-ratio"})
    spec[o] = true;
  spec["no-horizon"] = false;
  spec["below-horizon"] = false;
  spec["no-camera-motion"] = false;
}

CascadeParams cascade_params(const Args& a) {
  CascadeParams p;
  p.select.threshold = a.number("threshold", p.select.threshold);
  p.select.max_count = a.integer("max", p.select.max_count);
  p.select.radius = a.integer("radius", p.select.radius);
  p.morph.w = a.integer("w", p.morph.w);
  p.p_min = a.number("p-min", p.p_min);
  p.tracker.min_track_length = a.integer("min-track", p.tracker.min_track_length);
  p.tracker.moving_frames = a.integer("moving-frames", p.tracker.moving_frames);
  p.use_horizon = !a.has("no-horizon");
  p.horizon.margin = a.integer("margin", p.horizon.margin);
  p.horizon.skyline_rise = a.number("skyline-rise", p.horizon.skyline_rise);
  p.scales = a.integer("scales", p.scales);
  if (a.has("no-camera-motion")) p.camera_motion = false;
  if (a.has("dead-pixels")) p.dead_pixels = read_dead_pixels(a.str("dead-pixels", ""));
  return p;
}

FlowDetectorParams flow_params(const Args& a) {
  FlowDetectorParams p;
  p.residual_px = a.number("residual", p.residual_px);
  p.residual_core_px = a.number("residual-core", p.residual_core_px);
  p.max_elongation = a.number("max-elongation", p.max_elongation);
  p.halo_ratio = a.number("halo-ratio", p.halo_ratio);
  p.downscale = a.integer("downscale", p.downscale);
  const std::string flow = a.str("flow", "pyramid");
  if (flow != "pyramid" && flow != "single") throw UsageError("--flow = '" + flow + "' is not one of pyramid, single");
  p.flow_method = flow == "pyramid" ? FlowDetectorParams::Flow::pyramid : FlowDetectorParams::Flow::single;
  if (p.flow_method == FlowDetectorParams::Flow::single && (a.has("warps") || a.has("levels")))
    throw UsageError("--warps and --levels are K5's: they need --flow pyramid");
  p.flow.iterations = a.integer("iterations", p.flow.iterations);
  p.flow.alpha = a.number("alpha", p.flow.alpha);
  p.pyramid.iterations = a.integer("iterations", p.pyramid.iterations);
  p.pyramid.alpha = a.number("alpha", p.pyramid.alpha);
  p.pyramid.warps = a.integer("warps", p.pyramid.warps);
  p.pyramid.levels = a.integer("levels", p.pyramid.levels);
  p.persist_frames = a.integer("persist", p.persist_frames);
  p.sample_gradient = a.number("sample-gradient", p.sample_gradient);
  p.grid = a.integer("grid", p.grid);
  p.use_horizon = !a.has("no-horizon");
  p.horizon.margin = a.integer("margin", p.horizon.margin);
  p.horizon.skyline_rise = a.number("skyline-rise", p.horizon.skyline_rise);
  p.below_horizon = a.has("below-horizon");
  return p;
}

std::string default_model_path(Sensor sensor) {
  if (const char* e = std::getenv("DAA_MODEL")) return e;
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  const std::string file = sensor == Sensor::synthetic ? "default.json" : std::string(to_string(sensor)) + ".json";
  // Installed: PREFIX/bin/daa -> PREFIX/share/daa/models; build tree: build/daa -> models/.
  for (const std::string rel : {"../share/daa/models/", "../models/", "models/"}) {
    const auto p = exe.parent_path() / (rel + file);
    if (std::filesystem::exists(p)) return p.lexically_normal().string();
  }
  return "";
}

ChosenModel choose_model(const Args& args, const FrameSource& source) {
  ChosenModel m;
  m.sensor = args.has("sensor") ? parse_sensor(args.str("sensor", "")) : source.sensor();
  m.path = args.str("model", default_model_path(m.sensor));
  if (m.path.empty())
    throw Error(ErrorCategory::io, std::string("no ") + to_string(m.sensor) +
                                       " model found ($DAA_MODEL unset, none under share/daa/models/ or models/ "
                                       "beside the tool); pass --model M or --model none");
  m.params = cascade_params(args);
  if (m.path == "none") return m;
  m.model = CascadeModel::load(m.path);
  // A model made by `daa train` names the stage 1 it was trained on; it runs on the same one.
  if (!args.has("scales") && m.model.trained_scales() > 0) m.params.scales = m.model.trained_scales();
  return m;
}

namespace {

// Boxes, track trails and the horizon on a colour copy of the frame.
class Annotator {
 public:
  explicit Annotator(std::string out) : out_(std::move(out)) {
    const std::string ext = std::filesystem::path(out_).extension().string();
    video_ = ext == ".avi" || ext == ".mp4" || ext == ".mkv";
    if (!video_) std::filesystem::create_directories(out_);
  }
  void add(const HostImage& frame, const FrameDetections& f, const Horizon& horizon) {
    cv::Mat g(frame.height(), frame.width(), frame.type() == PixelType::u16 ? CV_16U : CV_8U,
              const_cast<void*>(frame.data()));
    cv::Mat g8, img;
    if (frame.type() == PixelType::u16)
      g.convertTo(g8, CV_8U, 1.0 / 257);
    else
      g8 = g;
    cv::cvtColor(g8, img, cv::COLOR_GRAY2BGR);
    if (horizon.found)
      cv::line(img, cv::Point(0, static_cast<int>(horizon.row(0))),
               cv::Point(img.cols - 1, static_cast<int>(horizon.row(img.cols - 1))), cv::Scalar(255, 128, 0), 1);
    for (const Detection& d : f.detections) {
      if (d.stage >= 3 && d.track_id >= 0) trails_[d.track_id].push_back(cv::Point(int(d.x), int(d.y)));
      const cv::Scalar colour = d.stage >= 3   ? cv::Scalar(0, 255, 0)
                                : d.stage == 2 ? cv::Scalar(0, 200, 255)
                                               : cv::Scalar(0, 0, 200);
      if (d.stage == 1 && d.kind != DetectionKind::motion) continue;  // stage 1 clutter would hide the picture
      const int grow = d.stage >= 3 ? 4 : 1;
      cv::rectangle(
          img, cv::Rect(int(d.box.x) - grow, int(d.box.y) - grow, int(d.box.w) + 2 * grow, int(d.box.h) + 2 * grow),
          colour, d.stage >= 3 ? 2 : 1);
      if (d.stage >= 3)
        cv::putText(img, std::to_string(d.track_id), cv::Point(int(d.box.x + d.box.w) + 6, int(d.box.y)),
                    cv::FONT_HERSHEY_SIMPLEX, 0.4, colour, 1);
    }
    for (auto& [id, trail] : trails_) {
      if (trail.size() > 200) trail.erase(trail.begin(), trail.begin() + 100);
      for (std::size_t i = 1; i < trail.size(); ++i) cv::line(img, trail[i - 1], trail[i], cv::Scalar(0, 255, 0), 1);
    }
    if (video_) {
      if (!writer_.isOpened()) {
        const int fourcc = out_.size() > 4 && out_.substr(out_.size() - 4) == ".avi"
                               ? cv::VideoWriter::fourcc('M', 'J', 'P', 'G')
                               : cv::VideoWriter::fourcc('m', 'p', '4', 'v');
        writer_.open(out_, fourcc, 30.0, img.size(), true);
        if (!writer_.isOpened()) throw Error(ErrorCategory::io, "cannot write annotated video '" + out_ + "'");
      }
      writer_.write(img);
    } else {
      char name[32];
      std::snprintf(name, sizeof name, "/frame_%05d.png", f.frame);
      if (!cv::imwrite(out_ + name, img)) throw Error(ErrorCategory::io, "cannot write '" + out_ + name + "'");
    }
  }

 private:
  std::string out_;
  bool video_ = false;
  cv::VideoWriter writer_;
  std::map<int, std::vector<cv::Point>> trails_;
};

// --motion: one JSON line per frame pair with the background motion (frame k-1 -> k: the
// flow detector's fit, the cascade's camera shift as a translation) and, on a synth: scene,
// the largest distance over the frame (every 8 px and the corners) between where that motion
// and the true camera motion take a pixel.
std::string motion_json_line(int frame, const std::vector<double>& m, const SynthScene* scene, int width, int height) {
  nlohmann::json j;
  j["frame"] = frame;
  j["motion"] = m;
  if (scene) {
    double worst = 0;
    auto at = [&](double x, double y) {
      const double w = m.size() == 9 ? m[6] * x + m[7] * y + m[8] : 1.0;
      const double fx = (m[0] * x + m[1] * y + m[2]) / w, fy = (m[3] * x + m[4] * y + m[5]) / w;
      double u = 0, v = 0;
      scene->background_flow(x, y, u, v);
      worst = std::max(worst, std::hypot(fx - (x + u), fy - (y + v)));
    };
    for (int y = 0; y < height; y += 8)
      for (int x = 0; x < width; x += 8) at(x, y);
    for (int y : {0, height - 1})
      for (int x : {0, width - 1}) at(x, y);
    j["max_error_px"] = worst;
  }
  return j.dump();
}

// One detector run over one input: one JSON line per frame to `out`, as each frame completes.
struct DetectRun {
  int frames = 0;
  long stage3 = 0;
  int width = 0, height = 0;
  double seconds = 0;
  /// Summed time per stage over the frames, in first-seen order: "decode" (the frame
  /// source), the detector's own stages (FrameDetections::stages), "output" (JSON line,
  /// annotation).
  std::vector<StageTime> stages;
  void add(const std::string& name, double ms) {
    for (auto& st : stages)
      if (st.name == name) {
        st.ms += ms;
        return;
      }
    stages.push_back({name, ms});
  }
  std::string flow;  ///< the flow detector's flow as run
};

double ms_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

DetectRun detect_input(Context& ctx, const std::string& method, const Args& args, const std::string& input,
                       FrameSource& source, std::ostream& out, const std::string& output, int max_frames,
                       Annotator* annotate, bool quiet) {
  // A fresh detector per input: tracks and the horizon never carry over between inputs.
  std::unique_ptr<CascadeDetector> cascade;
  std::unique_ptr<FlowDetector> flow;
  if (method == "cascade") {
    ChosenModel m = choose_model(args, source);  // "none": stage 2 keeps every candidate
    if (!quiet)
      std::cerr << "daa detect: " << input << ": " << to_string(m.sensor) << " sensor, model " << m.path << ", "
                << m.params.scales << (m.params.scales == 1 ? " scale\n" : " scales\n");
    cascade = std::make_unique<CascadeDetector>(ctx, std::move(m.model), m.params);
  } else {
    flow = std::make_unique<FlowDetector>(ctx, flow_params(args));
    if (!flow->flow_note().empty()) std::cerr << "daa detect: note: " << flow->flow_note() << "\n";
  }
  std::ofstream motion;
  if (args.has("motion")) {
    if (cascade && args.has("no-camera-motion"))
      throw UsageError("--motion with the cascade writes its camera motion: drop --no-camera-motion");
    motion.open(args.str("motion", ""), std::ios::trunc);
    if (!motion) throw Error(ErrorCategory::io, "cannot write --motion '" + args.str("motion", "") + "'");
  }
  const auto t0 = std::chrono::steady_clock::now();
  HostImage frame;
  DetectRun run;
  const int total = max_frames ? (source.frame_count() ? std::min(max_frames, source.frame_count()) : max_frames)
                               : source.frame_count();
  for (auto t_decode = std::chrono::steady_clock::now();
       (max_frames == 0 || run.frames < max_frames) && source.next(frame);
       t_decode = std::chrono::steady_clock::now()) {
    const auto t_detect = std::chrono::steady_clock::now();
    run.add("decode", ms_between(t_decode, t_detect));
    FrameDetections f;
    try {
      f = cascade ? cascade->process(frame) : flow->process(frame);
    } catch (const Error& e) {
      throw Error(e.category(), "'" + input + "': " + e.what());
    }
    const auto t_output = std::chrono::steady_clock::now();
    for (const auto& st : f.stages) run.add(st.name, st.ms);
    run.add("detector_other", ms_between(t_detect, t_output) - f.ms);  // the call outside its stages
    out << detections_json_line(f) << '\n';
    out.flush();
    if (!out) throw Error(ErrorCategory::io, "writing '" + output + "' failed at frame " + std::to_string(f.frame));
    if (motion.is_open() && f.frame > 0) {
      const std::array<double, 2> shift = cascade ? cascade->camera_shift() : std::array<double, 2>{};
      const std::vector<double> m =
          flow ? flow->last_background_motion() : std::vector<double>{1, 0, shift[0], 0, 1, shift[1]};
      motion << motion_json_line(f.frame, m, source.scene(), f.width, f.height) << '\n';
      if (!motion) throw Error(ErrorCategory::io, "writing --motion '" + args.str("motion", "") + "' failed");
    }
    for (const auto& d : f.detections) run.stage3 += d.stage >= 3;
    if (annotate) annotate->add(frame, f, cascade ? cascade->horizon() : flow->horizon());
    run.add("output", ms_between(t_output, std::chrono::steady_clock::now()));
    ++run.frames;
    if (!quiet && (run.frames % 25 == 0 || run.frames == total)) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::cerr << "daa detect: frame " << run.frames << (total ? "/" + std::to_string(total) : std::string()) << ", "
                << (s > 0 ? run.frames / s : 0.0) << " fps, " << run.stage3 << " stage 3 detections\n";
    }
  }
  if (run.frames == 0) throw Error(ErrorCategory::io, "'" + input + "' holds no frame");
  run.width = frame.width();
  run.height = frame.height();
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (flow) run.flow = flow->flow_used() == FlowDetectorParams::Flow::pyramid ? "K5" : "K4, host pre-warp";
  return run;
}

// --manifest: the inputs of this shard, each to OUTDIR/<output_stem>.jsonl, written under a
// temporary name and renamed when complete; an existing output is skipped (a rerun resumes).
int detect_manifest(Context& ctx, const std::string& method, const Args& args, int max_frames, bool quiet) {
  const auto all = read_manifest(args.str("manifest", ""));
  const Shard shard = parse_shard(args);
  const std::string dir = args.str("output", "");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw Error(ErrorCategory::io, "cannot create the output folder -o '" + dir + "'");
  int done = 0, skipped = 0;
  long stage3 = 0;
  const auto mine = entries_of_shard(all, shard);
  for (const ManifestEntry& e : mine) {
    const std::string path = (std::filesystem::path(dir) / (output_stem(e.input) + ".jsonl")).string();
    if (std::filesystem::exists(path)) {
      ++skipped;
      if (!quiet) std::cerr << "daa detect: skip '" << e.input << "': " << path << " exists\n";
      continue;
    }
    auto source = FrameSource::open(e.input);
    const std::string tmp = temporary_path(path);
    DetectRun run;
    {
      std::ofstream out(tmp, std::ios::trunc);
      if (!out) throw Error(ErrorCategory::io, "cannot write '" + tmp + "'");
      try {
        run = detect_input(ctx, method, args, e.input, *source, out, path, max_frames, nullptr, true);
      } catch (...) {
        out.close();
        std::remove(tmp.c_str());
        throw;
      }
      out.close();
      if (!out) throw Error(ErrorCategory::io, "writing '" + tmp + "' failed");
    }
    commit_file(tmp, path);
    ++done;
    stage3 += run.stage3;
    if (!quiet)
      std::cerr << "daa detect: '" << e.input << "' -> " << path << " (" << run.frames << " frames, " << run.stage3
                << " stage 3 detections, " << run.seconds << " s)\n";
  }
  std::cout << "daa detect: shard " << shard.index << "/" << shard.count << " of '" << args.str("manifest", "")
            << "': " << mine.size() << " of " << all.size() << " inputs, " << done << " run, " << skipped
            << " skipped (output exists), " << stage3 << " stage 3 detections -> " << dir << "\n";
  return 0;
}

}  // namespace

int cmd_detect(const std::vector<std::string>& argv) {
  std::map<std::string, bool> spec = {{"backend", true},  {"method", true},   {"output", true},
                                      {"annotate", true}, {"frames", true},   {"write-truth", true},
                                      {"quiet", false},   {"manifest", true}, {"shard", true}};
  add_detector_options(spec);
  Args args(
      expand_short_output(argv), spec,
      std::string("usage: daa detect --method cascade|flow [--backend B] INPUT -o detections.jsonl\n"
                  "                  [--annotate OUT] [--frames N] [--write-truth T.json] [options]\n"
                  "       daa detect --method cascade|flow --manifest LIST.txt [--shard i/n] -o OUTDIR [options]\n\n"
                  "Runs a detector frame by frame and writes one JSON line per frame: each detection\n"
                  "with centre, box, score, polarity, track id, track length and the stage that kept\n"
                  "it (1, 2 or 3). INPUT is a video file, an image sequence (frame_%04d.png or\n"
                  "'dir/*.png') or a generated scene:\n") +
          kSynthSpecHelp +
          "--annotate OUT writes OUT as a video (.avi, .mp4) or a folder of PNGs with boxes (green:\n"
          "stage 3, orange: stage 2) and track trails. --write-truth writes a synth: scene's truth.\n\n"
          "--manifest LIST.txt: one INPUT per line (a tab and its truth file may follow; '#' starts a\n"
          "comment). Each input of this shard is written to OUTDIR/<name>.jsonl, the name derived from\n"
          "the input; the file appears complete or not at all, and an input whose file exists is\n"
          "skipped, so rerunning a killed shard resumes it. --shard i/n runs the inputs k with\n"
          "k % n == i; --shard n takes i from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX.\n\n" +
          kDetectorOptionsHelp);
  const bool manifest = args.has("manifest");
  if (manifest) {
    args.expect_positional(0, "no INPUT with --manifest (the manifest lists them)");
    if (args.has("annotate") || args.has("write-truth") || args.has("motion"))
      throw UsageError("--annotate, --write-truth and --motion take one INPUT, not --manifest");
  } else {
    args.expect_positional(1, "one INPUT");
    if (args.has("shard")) throw UsageError("--shard needs --manifest LIST.txt");
  }
  if (!args.has("output")) throw UsageError(manifest ? "-o OUTDIR is required" : "-o detections.jsonl is required");
  const std::string method = args.str("method", "cascade");
  if (method != "cascade" && method != "flow")
    throw UsageError("--method = '" + method + "' is not one of cascade, flow");
  const std::string output = args.str("output", "");
  const int max_frames = args.integer("frames", 0);
  if (max_frames < 0) throw UsageError("--frames must be >= 0");
  if (manifest) parse_shard(args);  // bad --shard values before any work

  Context ctx = open_context(args);
  if (method == "cascade") {
    if (args.has("sensor")) parse_sensor(args.str("sensor", ""));  // bad values before any work
    const std::string m = args.str("model", "none");
    if (m != "none") CascadeModel::load(m);  // an unreadable model fails before any work
  }
  const bool quiet = args.has("quiet");
  if (manifest) return detect_manifest(ctx, method, args, max_frames, quiet);

  const std::string input = args.positional()[0];
  auto source = FrameSource::open(input);
  if (args.has("write-truth")) {
    if (!source->scene()) throw UsageError("--write-truth needs a synth: INPUT");
    write_truth_json(args.str("write-truth", ""), *source->scene());
  }
  std::ofstream out(output, std::ios::trunc);
  if (!out) throw Error(ErrorCategory::io, "cannot write '" + output + "'");
  std::unique_ptr<Annotator> annotate;
  if (args.has("annotate")) annotate = std::make_unique<Annotator>(args.str("annotate", ""));
  const DetectRun run = detect_input(ctx, method, args, input, *source, out, output, max_frames, annotate.get(), quiet);
  const std::string label = run.flow.empty() ? method : method + " (" + run.flow + ")";
  std::cout << "daa detect: " << label << " on " << ctx.backend_name() << ", " << run.frames << " frames of "
            << run.width << "x" << run.height << " in " << run.seconds << " s (" << run.frames / run.seconds
            << " fps), " << run.stage3 << " stage 3 detections -> " << output << "\n";
  std::cout << "daa detect: ms per frame:";
  for (const auto& st : run.stages) std::cout << " " << st.name << " " << st.ms / run.frames;
  std::cout << "\n";
  return 0;
}

}  // namespace daa::cli
