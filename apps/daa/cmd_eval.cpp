// daa eval DETECTIONS.jsonl TRUTH.json [--radius R] [--min-sbr S] [--roc ROC.png] [--json OUT]
// daa eval --manifest LIST.txt [--shard i/n] --detections DIR -o EVALDIR; daa eval --merge EVALDIR...
// Per-stage TP rate and FP/frame, the ROC curves, and a table shaped like Dey et al.'s
// Tables 3 and 4 (FP/frame of each stage at given TP rates).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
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

// The table and the optional ROC / JSON of one evaluation (one file, or a merged corpus).
void report(const EvalResult& r, double radius, double min_sbr, const Args& args, const std::string& title) {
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
  if (args.has("roc")) write_roc_png(args.str("roc", ""), r, args.str("title", title));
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
}

// The truth of a manifest entry: its truth file, or a synth: input's own scene.
GroundTruth truth_of_entry(const std::string& input, const std::string& truth) {
  if (!truth.empty()) return read_ground_truth(truth);
  if (input.rfind("synth:", 0) != 0)
    throw Error(ErrorCategory::invalid_argument,
                "manifest input '" + input + "' names no truth file (only synth: inputs carry their own)");
  return truth_of(*FrameSource::open(input)->scene());
}

EvalResult evaluate_named(const std::vector<FrameDetections>& dets, const GroundTruth& truth, double radius,
                          double min_sbr, const std::string& what_dets, const std::string& what_truth) {
  try {
    return evaluate(dets, truth, radius, min_sbr);
  } catch (const Error& e) {
    throw Error(e.category(), "'" + what_dets + "' does not match '" + what_truth + "': " + e.what());
  }
}

constexpr const char* kRecordFormat = "daa eval record 1";

// --manifest: each input of this shard scored on its own, its record (what --merge pools)
// written to EVALDIR/<output_stem>.eval.json atomically; an existing record is skipped.
int eval_manifest(const Args& args, double radius, double min_sbr) {
  if (!args.has("detections")) throw UsageError("--manifest needs --detections DIR (the -o folder of daa detect)");
  if (!args.has("output")) throw UsageError("--manifest needs -o EVALDIR (where the records go)");
  const auto all = read_manifest(args.str("manifest", ""));
  const Shard shard = parse_shard(args);
  const std::string det_dir = args.str("detections", ""), dir = args.str("output", "");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw Error(ErrorCategory::io, "cannot create the output folder -o '" + dir + "'");
  int done = 0, skipped = 0;
  const auto mine = entries_of_shard(all, shard);
  for (const ManifestEntry& e : mine) {
    const std::string stem = output_stem(e.input);
    const std::string path = (std::filesystem::path(dir) / (stem + ".eval.json")).string();
    if (std::filesystem::exists(path)) {
      ++skipped;
      continue;
    }
    const std::string dets_path =
        std::filesystem::absolute(std::filesystem::path(det_dir) / (stem + ".jsonl")).string();
    if (!std::filesystem::exists(dets_path))
      throw Error(ErrorCategory::io, "no detections for manifest input '" + e.input + "': '" + dets_path +
                                         "' is missing (run daa detect --manifest on this shard first)");
    const EvalResult r = evaluate_named(read_detections(dets_path), truth_of_entry(e.input, e.truth), radius, min_sbr,
                                        dets_path, e.truth.empty() ? e.input : e.truth);
    nlohmann::json j;
    j["format"] = kRecordFormat;
    j["input"] = e.input;
    j["truth"] = e.truth.empty() ? "" : std::filesystem::absolute(e.truth).string();
    j["detections"] = dets_path;
    j["radius"] = radius;
    j["min_sbr"] = min_sbr;
    j["frames"] = r.frames;
    j["truth_count"] = r.truth_count;
    for (int k = 0; k < 3; ++k)
      j["as_run"].push_back(
          {{"stage", k + 1}, {"tp", r.at_default[k].tp_rate}, {"fp_per_frame", r.at_default[k].fp_per_frame}});
    write_text_file(path, j.dump(1) + "\n");
    ++done;
  }
  std::cout << "daa eval: shard " << shard.index << "/" << shard.count << " of '" << args.str("manifest", "")
            << "': " << mine.size() << " of " << all.size() << " inputs, " << done << " scored, " << skipped
            << " skipped (record exists) -> " << dir << "\n";
  return 0;
}

// --merge EVALDIR...: every record pooled into one evaluation (frames of different inputs
// never match each other: each input's frames are numbered after the previous input's), a
// line per input, then the usual table, ROC and JSON.
int eval_merge(const Args& args) {
  if (args.positional().empty()) throw UsageError("--merge needs one or more EVALDIR folders (daa eval --manifest -o)");
  std::vector<nlohmann::json> records;
  for (const std::string& dir : args.positional()) {
    if (!std::filesystem::is_directory(dir)) throw Error(ErrorCategory::io, "--merge: '" + dir + "' is not a folder");
    for (const auto& f : std::filesystem::directory_iterator(dir)) {
      const std::string name = f.path().filename().string();
      if (name.size() < 10 || name.substr(name.size() - 10) != ".eval.json") continue;
      std::ifstream in(f.path());
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(in);
        if (j.at("format") != kRecordFormat) throw std::runtime_error("not a daa eval record");
      } catch (const std::exception& e) {
        throw Error(ErrorCategory::io, "--merge: '" + f.path().string() + "' is not a daa eval record: " + e.what());
      }
      records.push_back(std::move(j));
    }
  }
  // Manifest order when a manifest is given (and every input must be there), else by input.
  std::map<std::string, std::size_t> order;
  if (args.has("manifest")) {
    const auto all = read_manifest(args.str("manifest", ""));
    for (std::size_t k = 0; k < all.size(); ++k) order.emplace(all[k].input, k);
    std::set<std::string> have;
    for (const auto& j : records) have.insert(j.at("input").get<std::string>());
    std::vector<std::string> missing;
    for (const auto& e : all)
      if (!have.count(e.input)) missing.push_back(e.input);
    if (!missing.empty()) {
      std::string list;
      for (std::size_t k = 0; k < missing.size() && k < 5; ++k) list += (k ? ", '" : "'") + missing[k] + "'";
      throw Error(ErrorCategory::io, "--merge: " + std::to_string(missing.size()) + " of " +
                                         std::to_string(all.size()) + " manifest inputs have no record (" + list +
                                         (missing.size() > 5 ? ", ..." : "") + "); rerun their shards");
    }
    std::erase_if(records, [&](const nlohmann::json& j) { return !order.count(j.at("input").get<std::string>()); });
  }
  if (records.empty()) throw Error(ErrorCategory::io, "--merge: no *.eval.json record in the folders given");
  std::sort(records.begin(), records.end(), [&](const nlohmann::json& a, const nlohmann::json& b) {
    const std::string ia = a.at("input"), ib = b.at("input");
    if (!order.empty()) return order.at(ia) < order.at(ib);
    return ia < ib;
  });
  for (std::size_t k = 1; k < records.size(); ++k)
    if (records[k].at("input") == records[k - 1].at("input"))
      throw Error(ErrorCategory::io, "--merge: input '" + records[k].at("input").get<std::string>() +
                                         "' has two records (the same folder given twice?)");
  const double radius = records[0].at("radius"), min_sbr = records[0].at("min_sbr");
  std::vector<FrameDetections> pooled;
  GroundTruth pooled_truth;
  std::cout << "| input | frames | truth | stage 3 TP% | stage 3 FP/frame |\n|---|---:|---:|---:|---:|\n";
  for (const auto& j : records) {
    const std::string input = j.at("input"), truth_path = j.at("truth"), dets_path = j.at("detections");
    if (j.at("radius") != radius || j.at("min_sbr") != min_sbr)
      throw Error(ErrorCategory::invalid_argument, "--merge: the record of '" + input +
                                                       "' was scored with another --radius or --min-sbr than '" +
                                                       records[0].at("input").get<std::string>() + "'");
    auto dets = read_detections(dets_path);
    GroundTruth truth = truth_of_entry(input, truth_path);
    // Check the pairing as the record was made, then renumber into the pool.
    const EvalResult one =
        evaluate_named(dets, truth, radius, min_sbr, dets_path, truth_path.empty() ? input : truth_path);
    std::cout << "| " << input << " | " << one.frames << " | " << one.truth_count << " | " << std::fixed
              << std::setprecision(1) << 100 * one.at_default[2].tp_rate << " | " << std::setprecision(3)
              << one.at_default[2].fp_per_frame << std::defaultfloat << " |\n";
    const int offset = pooled_truth.frames;
    for (auto& f : dets) {
      f.frame += offset;
      f.width = f.height = 0;  // inputs may differ in size; each was checked above
      pooled.push_back(std::move(f));
    }
    for (auto t : truth.truth) {
      if (t.frame < 0 || t.frame >= truth.frames) continue;
      t.frame += offset;
      pooled_truth.truth.push_back(t);
    }
    pooled_truth.frames += truth.frames;
  }
  std::cout << "\n" << records.size() << " inputs merged\n";
  const EvalResult r = evaluate(pooled, pooled_truth, radius, min_sbr);
  report(r, radius, min_sbr, args, std::to_string(records.size()) + " inputs");
  return 0;
}

}  // namespace

int cmd_eval(const std::vector<std::string>& argv) {
  Args args(expand_short_output(argv),
            {{"radius", true},
             {"min-sbr", true},
             {"roc", true},
             {"json", true},
             {"title", true},
             {"manifest", true},
             {"shard", true},
             {"detections", true},
             {"output", true},
             {"merge", false}},
            "usage: daa eval DETECTIONS.jsonl TRUTH.json [--radius R] [--min-sbr S] [--roc ROC.png]\n"
            "                [--json OUT.json] [--title T]\n"
            "       daa eval --manifest LIST.txt [--shard i/n] --detections DIR -o EVALDIR [--radius R] [--min-sbr S]\n"
            "       daa eval --merge EVALDIR... [--manifest LIST.txt] [--roc ROC.png] [--json OUT.json] [--title T]\n\n"
            "Scores `daa detect` output against ground truth (daa synth truth, or data/labels/*.json).\n"
            "A truth entry is found when a detection lies within R px (default 4) of its centre or\n"
            "inside its box grown by R; detections on no truth entry are false positives. Stage 1 is\n"
            "swept on the K2 response, stage 2 on the SVM log-likelihood ratio, stage 3 on the\n"
            "minimum track length. Targets with an SBR below S are neither counted nor false.\n\n"
            "Corpus runs: --manifest scores each input of this shard (--shard as in daa detect) from\n"
            "DIR/<name>.jsonl against the truth file the manifest names beside it (synth: inputs: their\n"
            "own) into EVALDIR/<name>.eval.json, skipping records that exist. --merge pools the records\n"
            "of every EVALDIR into one evaluation (a line per input, then the table and ROC); with\n"
            "--manifest it fails when an input has no record.\n");
  const double radius = args.number("radius", 4.0);
  if (!(radius >= 0)) throw UsageError("--radius must be >= 0");
  const double min_sbr = args.number("min-sbr", 0.0);
  if (args.has("merge")) {
    if (args.has("shard") || args.has("detections") || args.has("output") || args.has("radius") || args.has("min-sbr"))
      throw UsageError(
          "--merge takes the records' own --radius and --min-sbr; --shard, --detections and -o belong "
          "to --manifest runs");
    return eval_merge(args);
  }
  if (args.has("manifest")) {
    args.expect_positional(0, "no DETECTIONS or TRUTH with --manifest (the manifest lists the inputs)");
    parse_shard(args);  // bad --shard values before any work
    return eval_manifest(args, radius, min_sbr);
  }
  if (args.has("shard") || args.has("detections"))
    throw UsageError("--shard and --detections need --manifest LIST.txt");
  args.expect_positional(2, "DETECTIONS.jsonl and TRUTH.json");
  const auto dets = read_detections(args.positional()[0]);
  const auto truth = read_ground_truth(args.positional()[1]);
  const EvalResult r = evaluate_named(dets, truth, radius, min_sbr, args.positional()[0], args.positional()[1]);
  report(r, radius, min_sbr, args, args.positional()[0]);
  return 0;
}

}  // namespace daa::cli
