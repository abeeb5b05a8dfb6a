// Evaluation of detections against ground truth, per stage, as in Dey et al. 2011 section 6:
// stage 1 swept on the K2 response, stage 2 on the LUT log-likelihood ratio, stage 3 on the
// minimum track length (over the detections on moving tracks); a truth entry is found when a detection of the stage
// lies on it, and every detection that lies on no truth entry is a false positive.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "daa/detect.h"
#include "daa/error.h"
#include "json_int.h"

namespace daa {

using nlohmann::json;

std::string detections_json_line(const FrameDetections& f) {
  json j;
  j["frame"] = f.frame;
  j["width"] = f.width;
  j["height"] = f.height;
  j["ms"] = std::round(f.ms * 1000) / 1000;
  j["detections"] = json::array();
  for (const Detection& d : f.detections) {
    json dj = {{"x", d.x},
               {"y", d.y},
               {"box", {d.box.x, d.box.y, d.box.w, d.box.h}},
               {"score", d.score},
               {"polarity", to_string(d.kind)},
               {"track", d.track_id},
               {"track_length", d.track_length},
               {"moving", d.moving},
               {"stage", d.stage},
               {"response", d.response},
               {"llr", d.llr},
               {"above_horizon", d.above_horizon}};
    if (d.level) dj["level"] = d.level;  // scale pyramid only: a level-0 run's lines are as before
    j["detections"].push_back(std::move(dj));
  }
  return j.dump();
}

std::vector<FrameDetections> read_detections(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(ErrorCategory::io, "cannot open detections '" + path + "'");
  std::vector<FrameDetections> r;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    try {
      const json j = json::parse(line);
      FrameDetections f;
      f.frame = detail::json_int(j.at("frame"), "frame");
      f.width = detail::json_int_or(j, "width", 0);
      f.height = detail::json_int_or(j, "height", 0);
      f.ms = j.value("ms", 0.0);
      for (const auto& d : j.at("detections")) {
        Detection e;
        e.x = d.at("x").get<double>();
        e.y = d.at("y").get<double>();
        const auto& b = d.at("box");
        e.box = {b.at(0).get<double>(), b.at(1).get<double>(), b.at(2).get<double>(), b.at(3).get<double>()};
        e.score = d.value("score", 0.0);
        const std::string pol = d.value("polarity", "bright");
        e.kind = pol == "dark" ? DetectionKind::dark : pol == "motion" ? DetectionKind::motion : DetectionKind::bright;
        e.track_id = detail::json_int_or(d, "track", -1);
        e.track_length = detail::json_int_or(d, "track_length", 0);
        e.moving = d.value("moving", false);
        e.stage = detail::json_int(d.at("stage"), "stage");
        e.response = d.value("response", 0.0);
        e.llr = d.value("llr", 0.0);
        e.above_horizon = d.value("above_horizon", true);
        e.level = detail::json_int_or(d, "level", 0);
        f.detections.push_back(e);
      }
      r.push_back(std::move(f));
    } catch (const json::exception& e) {
      throw Error(ErrorCategory::io, "detections '" + path + "' line " + std::to_string(lineno) + ": " + e.what());
    }
  }
  return r;
}

std::vector<Point> read_dead_pixels(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(ErrorCategory::io, "cannot open dead pixels '" + path + "'");
  std::vector<Point> out;
  try {
    const json j = json::parse(in);
    if (!j.is_array()) throw Error(ErrorCategory::io, "dead pixels '" + path + "' is not a JSON list of [x, y]");
    for (const auto& xy : j) {
      if (!xy.is_array() || xy.size() != 2 || !xy[0].is_number() || !xy[1].is_number())
        throw Error(ErrorCategory::io, "dead pixels '" + path + "' entry " + xy.dump() + " is not [x, y]");
      out.push_back({detail::json_int(xy[0], "x"), detail::json_int(xy[1], "y")});
    }
  } catch (const json::exception& e) {
    throw Error(ErrorCategory::io, "dead pixels '" + path + "' is not a JSON list of [x, y]: " + e.what());
  }
  return out;
}

GroundTruth read_ground_truth(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(ErrorCategory::io, "cannot open ground truth '" + path + "'");
  GroundTruth g;
  try {
    const json j = json::parse(in);
    if (j.contains("truth")) {  // data/labels/*.json (scripts/convert_labels.py)
      g.frames = detail::json_int(j.at("frames"), "frames");
      g.width = detail::json_int(j.at("width"), "width");
      g.height = detail::json_int(j.at("height"), "height");
      for (const auto& t : j.at("truth")) {
        TruthEntry e;
        e.frame = detail::json_int(t.at("frame"), "frame");
        e.id = detail::json_int_or(t, "id", 0);
        e.x = t.at("x").get<double>();
        e.y = t.at("y").get<double>();
        if (t.contains("box"))
          e.box = {t["box"].at(0).get<double>(), t["box"].at(1).get<double>(), t["box"].at(2).get<double>(),
                   t["box"].at(3).get<double>()};
        g.truth.push_back(e);
      }
    } else {  // daa synth ground truth (write_truth_json)
      const auto& c = j.at("config");
      g.frames = detail::json_int(c.at("frames"), "frames");
      g.width = detail::json_int(c.at("width"), "width");
      g.height = detail::json_int(c.at("height"), "height");
      for (const auto& f : j.at("frames")) {
        const int k = detail::json_int(f.at("index"), "index");
        for (const auto& t : f.at("targets")) {
          if (!t.value("visible", true)) continue;
          TruthEntry e;
          e.frame = k;
          e.id = detail::json_int(t.at("id"), "id");
          e.x = t.at("x").get<double>();
          e.y = t.at("y").get<double>();
          e.sbr = t.value("sbr", 0.0);
          g.truth.push_back(e);
        }
      }
    }
  } catch (const json::exception& e) {
    throw Error(ErrorCategory::io,
                "ground truth '" + path + "' is not daa synth truth nor converted labels: " + e.what());
  }
  return g;
}

namespace {

bool on_truth(const Detection& d, const TruthEntry& t, double radius) {
  if (std::hypot(d.x - t.x, d.y - t.y) <= radius) return true;
  if (t.box.w <= 0 || t.box.h <= 0) return false;
  return d.x >= t.box.x - radius && d.x <= t.box.x + t.box.w + radius && d.y >= t.box.y - radius &&
         d.y <= t.box.y + t.box.h + radius;
}

struct FrameMatch {
  std::vector<const Detection*> det;
  std::vector<std::vector<int>> hits;  ///< per detection: counted truth entries it lies on
  std::vector<bool> on_any;            ///< lies on some truth entry (counted or don't care)
  int counted = 0;                     ///< counted truth entries in the frame
};

// TP rate and FP/frame of the detections `keep` selects.
template <class Keep>
RocPoint operating_point(const std::vector<FrameMatch>& frames, int total_truth, double threshold, Keep keep) {
  long tp = 0, fp = 0;
  std::vector<char> found;
  for (const FrameMatch& f : frames) {
    found.assign(f.counted, 0);
    for (std::size_t i = 0; i < f.det.size(); ++i) {
      if (!keep(*f.det[i])) continue;
      if (!f.on_any[i]) ++fp;
      for (int t : f.hits[i]) found[t] = 1;
    }
    for (char c : found) tp += c;
  }
  RocPoint p;
  p.threshold = threshold;
  p.tp_rate = total_truth ? static_cast<double>(tp) / total_truth : 0.0;
  p.fp_per_frame = frames.empty() ? 0.0 : static_cast<double>(fp) / frames.size();
  return p;
}

std::vector<double> sweep_values(std::vector<double> v, std::size_t max_points) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  if (v.size() <= max_points) return v;
  std::vector<double> r;
  for (std::size_t i = 0; i < max_points; ++i) r.push_back(v[i * (v.size() - 1) / (max_points - 1)]);
  return r;
}

}  // namespace

EvalResult evaluate(const std::vector<FrameDetections>& dets, const GroundTruth& truth, double radius, double min_sbr) {
  EvalResult r;
  std::vector<std::vector<const TruthEntry*>> by_frame(std::max(truth.frames, 0));
  for (const TruthEntry& t : truth.truth)
    if (t.frame >= 0 && t.frame < truth.frames) by_frame[t.frame].push_back(&t);
  std::vector<FrameMatch> frames;
  std::set<int> seen;
  for (const FrameDetections& f : dets) {
    if (f.frame < 0 || f.frame >= truth.frames)
      throw Error(ErrorCategory::invalid_argument, "detections frame " + std::to_string(f.frame) +
                                                       " is outside the ground truth's " +
                                                       std::to_string(truth.frames) + " frames");
    if (f.width && truth.width && (f.width != truth.width || f.height != truth.height))
      throw Error(ErrorCategory::invalid_argument, "detections frame " + std::to_string(f.frame) + " is " +
                                                       std::to_string(f.width) + "x" + std::to_string(f.height) +
                                                       ", the ground truth is " + std::to_string(truth.width) + "x" +
                                                       std::to_string(truth.height));
    if (!seen.insert(f.frame).second)
      throw Error(ErrorCategory::invalid_argument, "detections frame " + std::to_string(f.frame) + " appears twice");
    FrameMatch m;
    std::vector<int> counted_index;
    for (const TruthEntry* t : by_frame[f.frame]) {
      const bool counted = !(t->sbr > 0 && t->sbr < min_sbr);
      counted_index.push_back(counted ? m.counted++ : -1);
    }
    for (const Detection& d : f.detections) {
      m.det.push_back(&d);
      m.hits.emplace_back();
      bool any = false;
      for (std::size_t k = 0; k < by_frame[f.frame].size(); ++k)
        if (on_truth(d, *by_frame[f.frame][k], radius)) {
          any = true;
          if (counted_index[k] >= 0) m.hits.back().push_back(counted_index[k]);
        }
      m.on_any.push_back(any);
    }
    r.truth_count += m.counted;
    frames.push_back(std::move(m));
  }
  r.frames = static_cast<int>(frames.size());
  const int total = r.truth_count;
  std::vector<double> responses, llrs;
  bool has_llr = false;
  int max_len = 0;
  for (const auto& f : dets)
    for (const auto& d : f.detections) {
      responses.push_back(d.response);
      llrs.push_back(d.llr);
      has_llr = has_llr || d.llr != 0.0;  // all zero: no stage 2 model ran
      max_len = std::max(max_len, d.track_length);
    }
  bool any_stage2 = false, any_stage3_capable = false;
  for (const auto& f : dets)
    for (const auto& d : f.detections) {
      any_stage2 = any_stage2 || d.stage >= 2;
      any_stage3_capable = any_stage3_capable || d.track_id >= 0;
    }
  for (double t : sweep_values(responses, 200))
    r.roc[0].push_back(operating_point(frames, total, t, [t](const Detection& d) { return d.response >= t; }));
  if (has_llr && any_stage2)
    for (double t : sweep_values(llrs, 200))
      r.roc[1].push_back(operating_point(frames, total, t, [t](const Detection& d) { return d.llr >= t; }));
  if (any_stage3_capable)
    for (int L = 1; L <= std::min(max_len, 60); ++L)
      r.roc[2].push_back(operating_point(
          frames, total, L, [L](const Detection& d) { return d.track_id >= 0 && d.moving && d.track_length >= L; }));
  for (int k = 0; k < 3; ++k)
    r.at_default[k] = operating_point(frames, total, k + 1, [k](const Detection& d) { return d.stage >= k + 1; });
  return r;
}

double fp_at_tp(const std::vector<RocPoint>& roc, double tp_rate) {
  double best = -1;
  for (const RocPoint& p : roc)
    if (p.tp_rate >= tp_rate - 1e-12 && (best < 0 || p.fp_per_frame < best)) best = p.fp_per_frame;
  return best;
}

}  // namespace daa
