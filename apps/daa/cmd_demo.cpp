// daa demo: the whole K1 -> K2 -> K3 frame pipeline on a built-in synthetic sky scene with
// small aircraft; prints per-stage times, the candidates and which planted targets were
// found, and writes an annotated PNG.
#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli_util.h"

namespace daa::cli {

namespace {

// Defaults that find the planted targets of the default scene and little else. A target
// of SBR 1.12 to 1.35 deviates by (SBR - 1) b = 0.066 to 0.3 from a sky of b = 0.55 to 0.85,
// and its K1 response is 0.06 or more (the weakest of seeds 1-9 gave 0.063); sensor noise
// (sigma 0.004) tops out near 0.02 in M+/M- (on a 3 MP frame threshold 0.02 let in 8 noise
// pixels, 0.015 over 180), cloud edges lower still. Dead pixels are real candidates too.
constexpr double kThreshold = 0.03;
constexpr int kRadius = 7;
constexpr int kMax = 100;
constexpr int kTargets = 8;
constexpr double kMatchPx = 3.0;  // a planted target is found by a candidate this close

const std::string kDemoUsage =
    "usage: daa demo [--backend B] [--width 4096] [--height 3000] [--seed S] [--targets 8]\n"
    "                [--w 2] [--threshold 0.03] [--radius 7] [--max 100] [--top 12] [--out demo.png]\n"
    "\n"
    "Runs the K1 -> K2 -> K3 frame pipeline on a built-in synthetic u8 sky scene (sky gradient,\n"
    "clouds, tilted horizon with ground below, sensor noise sigma 0.004, 8 dead pixels, and\n"
    "K small aircraft with SBR in [1.12, 1.35]), with a horizon mask so that the ground gives\n"
    "no candidates. Prints the backend, per-stage times, the candidates (count per polarity,\n"
    "the --top strongest with their K3 fit) and which planted targets were found (a candidate\n"
    "of the same polarity within 3 px), then writes an annotated PNG: candidates circled\n"
    "(yellow bright, cyan dark), planted targets in red squares, dead pixels in magenta.\n"
    "The scene is frame 0 of 'daa synth --width W --height H --seed S --targets K\n"
    "--horizon-tilt 0.01' (its truth.json lists the targets).\n"
    "\n"
    "  --backend B      reference, ..., auto (default auto; DAA_BACKEND sets it)\n"
    "  --width, --height frame size (default 4096 x 3000; up to 16 MP)\n"
    "  --seed S         scene seed (default 1)\n"
    "  --targets K      planted aircraft, [0, 1000] (default 8)\n"
    "  --w W            K1 half-window, [1, 64] (default 2)\n"
    "  --threshold T    K2 threshold in f(I) units (default 0.03, about 8 grey levels in u8)\n"
    "  --radius Q       K2 suppression radius (default 7)\n"
    "  --max N          K2 candidates kept per polarity (default 100)\n"
    "  --top N          candidates listed (default 12)\n"
    "  --out FILE       annotated PNG (default demo.png)\n";

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void write_annotated(const std::string& path, const SynthScene& scene, const HostImage& frame,
                     const FrameResult& result) {
  cv::Mat grey(frame.height(), frame.width(), CV_8U, const_cast<void*>(frame.data()));
  cv::Mat rgb;
  cv::cvtColor(grey, rgb, cv::COLOR_GRAY2BGR);
  const int r = std::max(6, frame.width() / 300), thick = std::max(1, frame.width() / 1500);
  const double font = std::max(0.35, frame.width() / 2400.0);
  for (std::size_t i = 0; i < scene.dead_pixels.size(); ++i) {
    const cv::Point p(scene.dead_pixels[i].x, scene.dead_pixels[i].y);
    cv::drawMarker(rgb, p, cv::Scalar(255, 0, 255), cv::MARKER_TILTED_CROSS, 2 * r, thick);
  }
  for (const Candidate& c : result.candidates)
    cv::circle(rgb, cv::Point(c.x, c.y), r,
               c.polarity == Polarity::bright ? cv::Scalar(0, 255, 255) : cv::Scalar(255, 255, 0), thick, cv::LINE_AA);
  for (const SynthTruth& t : scene.truth) {
    if (t.frame != 0 || !t.in_frame) continue;
    const int s = r * 2;
    const cv::Point p(static_cast<int>(std::lround(t.x)), static_cast<int>(std::lround(t.y)));
    cv::rectangle(rgb, p - cv::Point(s, s), p + cv::Point(s, s), cv::Scalar(0, 0, 255), thick);
    cv::putText(rgb, "T" + std::to_string(t.id), p + cv::Point(s + 2, -s), cv::FONT_HERSHEY_SIMPLEX, font,
                cv::Scalar(0, 0, 255), thick, cv::LINE_AA);
  }
  namespace fs = std::filesystem;
  const fs::path p(path);
  const fs::path tmp = p.parent_path() / ("." + p.filename().string() + ".tmp" + std::to_string(::getpid()) + ".png");
  bool ok = false;
  try {
    ok = cv::imwrite(tmp.string(), rgb);
  } catch (const cv::Exception& e) {
    std::remove(tmp.c_str());
    throw Error(ErrorCategory::io, "cannot write '" + path + "': " + e.what());
  }
  std::error_code ec;
  if (ok) fs::rename(tmp, p, ec);
  if (!ok || ec) {
    std::remove(tmp.c_str());
    throw Error(ErrorCategory::io, "cannot write '" + path + "'" + (ec ? ": " + ec.message() : std::string()));
  }
}

}  // namespace

int cmd_demo(const std::vector<std::string>& argv) {
  Args args(argv,
            {{"backend", true},
             {"width", true},
             {"height", true},
             {"seed", true},
             {"targets", true},
             {"w", true},
             {"threshold", true},
             {"radius", true},
             {"max", true},
             {"top", true},
             {"out", true}},
            kDemoUsage);
  args.expect_positional(0, "no positional arguments");
  SynthConfig sc;
  sc.width = args.integer("width", 4096);
  sc.height = args.integer("height", 3000);
  sc.type = PixelType::u8;
  sc.seed = static_cast<std::uint64_t>(args.integer("seed", 1));
  if (args.integer("seed", 1) < 0) throw UsageError("--seed = " + args.str("seed", "") + " is outside [0, 2147483647]");
  sc.targets = args.integer("targets", kTargets);
  sc.horizon = 0.8;
  sc.horizon_tilt = 0.01;
  PipelineConfig pc;
  pc.morph.w = args.integer("w", 2);
  pc.select.threshold = args.number("threshold", kThreshold);
  pc.select.radius = args.integer("radius", kRadius);
  pc.select.max_count = args.integer("max", kMax);
  const int top = args.integer("top", 12);
  if (top < 0) throw UsageError("--top = " + std::to_string(top) + " is outside [0, 2147483647]");
  const std::string out = args.str("out", "demo.png");

  // The scene (its config errors name the option: width, height, targets).
  const auto t0 = std::chrono::steady_clock::now();
  SynthScene scene;
  try {
    scene = plan_synth(sc);
  } catch (const Error& e) {
    std::string m = e.what();
    for (const char* f : {"width", "height", "targets"}) {
      const std::string key = std::string("config.") + f;
      for (auto pos = m.find(key); pos != std::string::npos; pos = m.find(key))
        m.replace(pos, key.size(), std::string("--") + f);
    }
    throw UsageError(m);
  }
  const HostImage frame = scene.render_frame(0);
  const double synth_ms = ms_since(t0);
  const HostImage mask_host = scene.sky_mask(0);

  Context ctx = open_context(args);
  pc.width = sc.width;
  pc.height = sc.height;
  pc.type = PixelType::u8;
  FramePipeline pipe = ctx.make_pipeline(pc);
  const Image mask = ctx.upload(mask_host);
  const FrameResult res = pipe.run(frame.view(), &mask);

  const DeviceInfo dev = ctx.device();
  std::size_t sky = 0;
  for (int y = 0; y < mask_host.height(); ++y)
    for (int x = 0; x < mask_host.width(); ++x) sky += mask_host.at<std::uint8_t>(x, y) != 0;
  std::printf("daa demo: K1 -> K2 -> K3 on a synthetic sky (seed %llu)\n", static_cast<unsigned long long>(sc.seed));
  std::printf("backend    %s (device: %s)\n", ctx.backend_name().c_str(), dev.name.c_str());
  std::printf("frame      %d x %d u8 (%.1f MP), horizon mask keeps %.1f %% (sky)\n", sc.width, sc.height,
              sc.width * double(sc.height) / 1e6, 100.0 * sky / (double(sc.width) * sc.height));
  std::printf("scene      %zu aircraft (SBR in [%.2f, %.2f]), %zu dead pixels, noise sigma %.3f\n",
              scene.targets.size(), kRandomSbrMin, kRandomSbrMax, scene.dead_pixels.size(), sc.noise);
  std::printf(
      "params     K1 w=%d; K2 threshold %.3f radius %d max %d per polarity; K3 r=%d sigma %.2f..%.2f refine %d\n",
      pc.morph.w, pc.select.threshold, pc.select.radius, pc.select.max_count, pc.fit.r, pc.fit.sigma_min,
      pc.fit.sigma_min + (pc.fit.sigma_count - 1) * pc.fit.sigma_step, pc.fit.refine);
  const StageTimes& t = res.times;
  std::printf("times ms   synth %.1f | upload %.1f  morph %.1f  select %.1f  fit %.1f  pipeline total %.1f\n", synth_ms,
              t.upload_ms, t.morph_ms, t.select_ms, t.fit_ms, t.total_ms);

  std::size_t nb = 0, nd = 0;
  for (const Candidate& c : res.candidates) (c.polarity == Polarity::bright ? nb : nd)++;
  std::printf("candidates %zu (bright %zu, dark %zu)\n", res.candidates.size(), nb, nd);
  std::vector<std::size_t> order(res.candidates.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return res.candidates[a].response > res.candidates[b].response;
  });
  auto fit_of = [&](std::size_t i) -> const Fit* { return i < res.fits.size() ? &res.fits[i] : nullptr; };
  // What each candidate is, as far as the truth knows.
  auto label = [&](std::size_t i) -> std::string {
    const Candidate& c = res.candidates[i];
    for (std::size_t d = 0; d < scene.dead_pixels.size(); ++d)
      if (scene.dead_pixels[d].x == c.x && scene.dead_pixels[d].y == c.y) return "dead pixel";
    for (const SynthTruth& tr : scene.truth)
      if (tr.frame == 0 && std::hypot(tr.x - c.x, tr.y - c.y) <= kMatchPx) return "target T" + std::to_string(tr.id);
    return "";
  };
  if (top > 0 && !order.empty()) {
    std::printf("  rank polarity      x      y  response  sigma_x  sigma_y    SBR\n");
    for (std::size_t k = 0; k < order.size() && k < static_cast<std::size_t>(top); ++k) {
      const std::size_t i = order[k];
      const Candidate& c = res.candidates[i];
      const Fit* f = fit_of(i);
      std::printf("  %4zu %-8s %6d %6d  %8.4f  %7.2f  %7.2f  %5.3f  %s\n", k + 1, to_string(c.polarity), c.x, c.y,
                  c.response, f ? f->descriptor[2] : NAN, f ? f->descriptor[3] : NAN, f ? f->descriptor[4] : NAN,
                  label(i).c_str());
    }
  }

  // Which planted targets were found.
  int visible = 0, found = 0;
  std::printf("planted targets (frame 0):\n");
  std::printf("    id shape polarity        x        y  planted SBR  found  rank  dist  fitted SBR\n");
  for (const SynthTruth& tr : scene.truth) {
    if (tr.frame != 0) continue;
    std::size_t best = order.size();
    double best_d = 1e300;
    for (std::size_t k = 0; k < order.size(); ++k) {
      const Candidate& c = res.candidates[order[k]];
      const double d = std::hypot(tr.x - c.x, tr.y - c.y);
      if (c.polarity == tr.polarity && d < best_d) best_d = d, best = k;
    }
    const bool hit = tr.visible && best < order.size() && best_d <= kMatchPx;
    visible += tr.visible;
    found += hit;
    std::printf("  %4d %-5s %-8s %8.1f %8.1f  %11.3f  %-5s", tr.id,
                tr.shape == SynthTarget::Shape::blob ? "blob" : "wing", to_string(tr.polarity), tr.x, tr.y, tr.sbr,
                !tr.visible ? "(hid)"
                : hit       ? "yes"
                            : "no");
    if (hit) {
      const Fit* f = fit_of(order[best]);
      std::printf("  %4zu  %4.1f  %10.3f", best + 1, best_d, f ? f->descriptor[4] : NAN);
    }
    std::printf("\n");
  }
  std::printf("found %d of %d visible planted targets (a candidate of the same polarity within %.0f px)\n", found,
              visible, kMatchPx);
  write_annotated(out, scene, frame, res);
  std::printf("wrote %s\n", out.c_str());
  return 0;
}

}  // namespace daa::cli
