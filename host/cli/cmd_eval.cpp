// daa eval DETECTIONS.jsonl TRUTH.json [--radius R] [--min-sbr S] [--roc ROC.png] [--json OUT]
// Per-stage TP rate and FP/frame, the ROC curves, and a table shaped like Dey et al.'s
// Tables 3 and 4 (FP/frame of each stage at given TP rates).
#include <cmath>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "cli_util.h"
#include "frame_source.h"

namespace daa::cli {

namespace {

std::string fp_text(double v) {
  if (v < 0) return "—";
  std::ostringstream s;
  s << std::setprecision(v < 0.1 ? 2 : 3) << v;
  return s.str();
}

// ROC: x = FP/frame on a log axis (1e-3 .. 1e3), y = TP %.
void write_roc_png(const std::string& path, const EvalResult& r, const std::string& title) {
  const int W = 720, H = 520, L = 70, R = 20, T = 40, B = 60;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const double lx0 = -3, lx1 = 3;
  auto px = [&](double fp) {
    const double l = std::log10(std::max(fp, 1e-3));
    return L + static_cast<int>((std::min(l, lx1) - lx0) / (lx1 - lx0) * (W - L - R));
  };
  auto py = [&](double tp) { return T + static_cast<int>((1 - tp) * (H - T - B)); };
  for (int e = -3; e <= 3; ++e) {
    cv::line(img, {px(std::pow(10, e)), T}, {px(std::pow(10, e)), H - B}, cv::Scalar(220, 220, 220));
    std::ostringstream s;
    s << "1e" << e;
    cv::putText(img, s.str(), {px(std::pow(10, e)) - 14, H - B + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0));
  }
  for (int t = 0; t <= 100; t += 20) {
    cv::line(img, {L, py(t / 100.0)}, {W - R, py(t / 100.0)}, cv::Scalar(220, 220, 220));
    cv::putText(img, std::to_string(t), {L - 30, py(t / 100.0) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0));
  }
  cv::rectangle(img, {L, T}, {W - R, H - B}, cv::Scalar(0, 0, 0));
  cv::putText(img, "false positives per frame (log)", {W / 2 - 110, H - 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
              cv::Scalar(0, 0, 0));
  cv::putText(img, "TP %", {10, T + 10}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
  cv::putText(img, title, {L, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
  const cv::Scalar colour[3] = {cv::Scalar(40, 40, 220), cv::Scalar(0, 160, 255), cv::Scalar(0, 160, 0)};
  const char* names[3] = {"Stage 1 (K2 response)", "Stage 2 (SVM LLR)", "Stage 3 (track length)"};
  int legend = 0;
  for (int k = 0; k < 3; ++k) {
    if (r.roc[k].empty()) continue;
    std::vector<RocPoint> pts = r.roc[k];
    std::sort(pts.begin(), pts.end(),
              [](const RocPoint& a, const RocPoint& b) { return a.fp_per_frame < b.fp_per_frame; });
    for (std::size_t i = 1; i < pts.size(); ++i)
      cv::line(img, {px(pts[i - 1].fp_per_frame), py(pts[i - 1].tp_rate)},
               {px(pts[i].fp_per_frame), py(pts[i].tp_rate)}, colour[k], 2, cv::LINE_AA);
    for (const auto& p : pts) cv::circle(img, {px(p.fp_per_frame), py(p.tp_rate)}, 2, colour[k], -1);
    cv::line(img, {W - R - 230, T + 20 + 18 * legend}, {W - R - 205, T + 20 + 18 * legend}, colour[k], 2);
    cv::putText(img, names[k], {W - R - 200, T + 24 + 18 * legend}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0));
    ++legend;
  }
  if (!cv::imwrite(path, img)) throw Error(ErrorCategory::io, "cannot write ROC '" + path + "'");
}

}  // namespace

int cmd_eval(const std::vector<std::string>& argv) {
  Args args(expand_short_output(argv),
            {{"radius", true}, {"min-sbr", true}, {"roc", true}, {"json", true}, {"title", true}},
            "usage: daa eval DETECTIONS.jsonl TRUTH.json [--radius R] [--min-sbr S] [--roc ROC.png]\n"
            "                [--json OUT.json] [--title T]\n\n"
            "Scores `daa detect` output against ground truth (daa synth truth, or data/labels/*.json).\n"
            "A truth entry is found when a detection lies within R px (default 4) of its centre or\n"
            "inside its box grown by R; detections on no truth entry are false positives. Stage 1 is\n"
            "swept on the K2 response, stage 2 on the SVM log-likelihood ratio, stage 3 on the\n"
            "minimum track length. Targets with an SBR below S are neither counted nor false.\n");
  args.expect_positional(2, "DETECTIONS.jsonl and TRUTH.json");
  const double radius = args.number("radius", 4.0);
  if (!(radius >= 0)) throw UsageError("--radius must be >= 0");
  const double min_sbr = args.number("min-sbr", 0.0);
  const auto dets = read_detections(args.positional()[0]);
  const auto truth = read_ground_truth(args.positional()[1]);
  EvalResult r;
  try {
    r = evaluate(dets, truth, radius, min_sbr);
  } catch (const Error& e) {
    throw Error(e.category(),
                "'" + args.positional()[0] + "' does not match '" + args.positional()[1] + "': " + e.what());
  }
  std::cout << "frames " << r.frames << ", truth entries " << r.truth_count << " (radius " << radius << " px"
            << (min_sbr > 0 ? ", SBR >= " + fp_text(min_sbr) : std::string()) << ")\n\n";
  std::cout << "as run        TP%      FP/frame\n";
  for (int k = 0; k < 3; ++k)
    std::cout << "  stage " << k + 1 << "   " << std::setw(6) << std::fixed << std::setprecision(1)
              << 100 * r.at_default[k].tp_rate << "   " << std::setw(9) << std::setprecision(3)
              << r.at_default[k].fp_per_frame << "\n";
  std::cout << std::defaultfloat
            << "\n| TP% | Stage 1 FP/frame | Stage 2 FP/frame | Stage 3 FP/frame | FP reduction (1 -> 3) |\n"
            << "|---:|---:|---:|---:|---:|\n";
  nlohmann::json table = nlohmann::json::array();
  for (double tp : {0.97, 0.95, 0.90, 0.80, 0.70, 0.60}) {
    const double a = fp_at_tp(r.roc[0], tp), b = fp_at_tp(r.roc[1], tp), c = fp_at_tp(r.roc[2], tp);
    std::string red = "—";
    if (a >= 0 && c >= 0)
      red = c > 0 ? fp_text(a / c) + "x" : "inf (no FP)";
    else if (a >= 0 && b >= 0)
      red = b > 0 ? fp_text(a / b) + "x (1 -> 2)" : "inf (1 -> 2)";
    std::cout << "| " << static_cast<int>(std::lround(tp * 100)) << "% | " << fp_text(a) << " | " << fp_text(b) << " | "
              << fp_text(c) << " | " << red << " |\n";
    table.push_back({{"tp", tp}, {"stage1_fp", a}, {"stage2_fp", b}, {"stage3_fp", c}});
  }
  if (args.has("roc")) write_roc_png(args.str("roc", ""), r, args.str("title", args.positional()[0]));
  if (args.has("json")) {
    nlohmann::json j;
    j["frames"] = r.frames;
    j["truth"] = r.truth_count;
    j["radius"] = radius;
    j["min_sbr"] = min_sbr;
    j["table"] = table;
    for (int k = 0; k < 3; ++k) {
      j["as_run"].push_back(
          {{"stage", k + 1}, {"tp", r.at_default[k].tp_rate}, {"fp_per_frame", r.at_default[k].fp_per_frame}});
      nlohmann::json roc = nlohmann::json::array();
      for (const auto& p : r.roc[k]) roc.push_back({p.threshold, p.tp_rate, p.fp_per_frame});
      j["roc"].push_back(roc);
    }
    write_text_file(args.str("json", ""), j.dump(1) + "\n");
  }
  return 0;
}

}  // namespace daa::cli
