// python/src/bind_detect.cpp - the detectors (daa.CascadeDetector, daa.FlowDetector), their
// per-frame results (daa.FrameDetections) and the evaluation against ground truth.
#include <cstdint>
#include <memory>
#include <string>

#include "daa_py.h"

namespace daa::py {
namespace {

// One detection as a numpy record (offsets taken from this struct).
struct DetectionRecord {
  double x, y, box_x, box_y, box_w, box_h, score, response, llr;
  std::int32_t track_id, track_length, stage, level;
  std::uint8_t kind;  ///< 0 bright, 1 dark, 2 motion
  bool moving, above_horizon;
};

nb::object detections_array(const std::vector<Detection>& dets) {
  nb::list names, formats, offsets;
  auto field = [&](const char* n, const char* f, std::size_t o) {
    names.append(n), formats.append(f), offsets.append(o);
  };
  field("x", "<f8", offsetof(DetectionRecord, x));
  field("y", "<f8", offsetof(DetectionRecord, y));
  field("box_x", "<f8", offsetof(DetectionRecord, box_x));
  field("box_y", "<f8", offsetof(DetectionRecord, box_y));
  field("box_w", "<f8", offsetof(DetectionRecord, box_w));
  field("box_h", "<f8", offsetof(DetectionRecord, box_h));
  field("score", "<f8", offsetof(DetectionRecord, score));
  field("response", "<f8", offsetof(DetectionRecord, response));
  field("llr", "<f8", offsetof(DetectionRecord, llr));
  field("track_id", "<i4", offsetof(DetectionRecord, track_id));
  field("track_length", "<i4", offsetof(DetectionRecord, track_length));
  field("stage", "<i4", offsetof(DetectionRecord, stage));
  field("level", "<i4", offsetof(DetectionRecord, level));
  field("kind", "u1", offsetof(DetectionRecord, kind));
  field("moving", "?", offsetof(DetectionRecord, moving));
  field("above_horizon", "?", offsetof(DetectionRecord, above_horizon));
  const nb::object dtype = struct_dtype(names, formats, offsets, sizeof(DetectionRecord));
  std::vector<DetectionRecord> r(dets.size());
  for (std::size_t i = 0; i < r.size(); ++i) {
    const Detection& d = dets[i];
    r[i] = {d.x,
            d.y,
            d.box.x,
            d.box.y,
            d.box.w,
            d.box.h,
            d.score,
            d.response,
            d.llr,
            d.track_id,
            d.track_length,
            d.stage,
            d.level,
            static_cast<std::uint8_t>(d.kind),
            d.moving,
            d.above_horizon};
  }
  return records_array(r.data(), r.size(), sizeof(DetectionRecord), dtype);
}

nb::dict horizon_dict(const Horizon& h) {
  nb::dict d;
  d["found"] = h.found, d["intercept"] = h.intercept, d["slope"] = h.slope;
  d["line_fits"] = h.line_fits;
  nb::list skyline;  // None where the line holds
  for (const double row : h.skyline) skyline.append(std::isnan(row) ? nb::none() : nb::cast(row));
  d["skyline"] = skyline;
  return d;
}

std::string path_of(nb::handle p) { return nb::cast<std::string>(nb::module_::import_("os").attr("fspath")(p)); }

/// A detector and the context it runs on (kept alive by the Python reference).
/// Released under the context's mutex: another thread may be running on that context.
template <class Detector>
struct PyDetector {
  ~PyDetector() {
    const std::lock_guard<std::mutex> lock(context->mutex);
    detector.reset();
  }
  nb::object owner;
  PyContext* context;
  std::unique_ptr<Detector> detector;
};
using PyCascade = PyDetector<CascadeDetector>;
using PyFlow = PyDetector<FlowDetector>;

template <class D>
FrameDetections process(D& self, nb::handle frame) {
  const InputImage in = input_image(frame, "frame");
  nb::gil_scoped_release unlocked;
  const std::lock_guard<std::mutex> lock(self.context->mutex);
  return self.detector->process(in.view);
}

FlowDetectorParams::Motion parse_motion(const std::string& name) {
  if (name == "similarity") return FlowDetectorParams::Motion::similarity;
  if (name == "affine") return FlowDetectorParams::Motion::affine;
  if (name == "homography") return FlowDetectorParams::Motion::homography;
  invalid("motion = '" + name + "' is not 'similarity', 'affine' or 'homography'");
}

}  // namespace

void bind_detect(nb::module_& m) {
  nb::class_<FrameDetections>(m, "FrameDetections", "Everything a detector reports for one frame.")
      .def_ro("frame", &FrameDetections::frame, "Frame index (0-based, counted by the detector).")
      .def_ro("width", &FrameDetections::width)
      .def_ro("height", &FrameDetections::height)
      .def_ro("ms", &FrameDetections::ms, "Wall-clock time of this frame, ms.")
      .def_prop_ro(
          "detections", [](const FrameDetections& f) { return detections_array(f.detections); },
          "Structured array: x, y (centre), box_x, box_y, box_w, box_h, score, response, llr, track_id, "
          "track_length, stage (1-3, the highest stage that kept it), kind (0 bright, 1 dark, 2 motion), "
          "moving, above_horizon.")
      .def("to_json", &detections_json_line, "The detections as one JSON line, as `daa detect` writes it.")
      .def("__len__", [](const FrameDetections& f) { return f.detections.size(); })
      .def("__repr__", [](const FrameDetections& f) {
        return "daa.FrameDetections(frame=" + std::to_string(f.frame) + ", " + std::to_string(f.detections.size()) +
               " detections)";
      });

  const CascadeParams cd;
  nb::class_<PyCascade>(m, "CascadeDetector",
                        "The three-stage cascade (Dey et al. 2011): K1/K2 candidates, K3 + SVM stage 2, tracker "
                        "stage 3. Frames one by one, same shape and dtype throughout.")
      .def(
          "__init__",
          [](PyCascade* self, nb::handle ctx, nb::handle model, double threshold, int radius, int max_count, int w,
             int r, bool use_horizon, double p_min, int min_track_length, int scales, bool camera_motion) {
            PyContext& c = nb::cast<PyContext&>(ctx);
            CascadeParams p;
            p.morph = MorphParams{w}, p.select = SelectParams{threshold, radius, max_count}, p.fit.r = r;
            p.use_horizon = use_horizon, p.p_min = p_min, p.tracker.min_track_length = min_track_length;
            p.scales = scales, p.camera_motion = camera_motion;
            CascadeModel mdl = model.is_none() ? CascadeModel() : CascadeModel::load(path_of(model));
            std::unique_ptr<CascadeDetector> det;
            {
              nb::gil_scoped_release unlocked;
              const std::lock_guard<std::mutex> lock(c.mutex);
              det = std::make_unique<CascadeDetector>(c.ctx, std::move(mdl), p);
            }
            new (self) PyCascade{nb::borrow(ctx), &c, std::move(det)};
          },
          "ctx"_a, "model"_a = nb::none(), "threshold"_a = cd.select.threshold, "radius"_a = cd.select.radius,
          "max_count"_a = cd.select.max_count, "w"_a = cd.morph.w, "r"_a = cd.fit.r, "use_horizon"_a = cd.use_horizon,
          "p_min"_a = cd.p_min, "min_track_length"_a = cd.tracker.min_track_length, "scales"_a = cd.scales,
          "camera_motion"_a = cd.camera_motion,
          "model: path of a trained stage 2 model (daa train; e.g. models/default.json), or None: stage 2 "
          "keeps every candidate (llr = 0). scales: levels of the scale pyramid stage 1 searches (1: the frame "
          "alone; a model made by daa train records the scales it was trained with). camera_motion: stage 3 "
          "predicts targets with the frame's global shift (False: the paper's tracker).")
      .def("process", &process<PyCascade>, "frame"_a,
           "Every stage 1 candidate of the frame, each marked with the highest stage that kept it.")
      .def_prop_ro(
          "horizon", [](PyCascade& d) { return horizon_dict(d.detector->horizon()); },
          "The last horizon estimate: {'found', 'intercept', 'slope', 'line_fits', 'skyline'}; the line "
          "intercept + slope x, raised to skyline[strip] where that is not None (HorizonParams::skyline_rise).")
      .def_prop_ro(
          "camera_shift",
          [](PyCascade& d) {
            const auto s = d.detector->camera_shift();
            return nb::make_tuple(s[0], s[1]);
          },
          "The last frame's content shift (x, y) against the frame before, px (camera_motion; 0 on the first "
          "frame or with camera_motion off).");

  const FlowDetectorParams fd;
  nb::class_<PyFlow>(m, "FlowDetector",
                     "The optical-flow detector (IDAAS): K4 flow, background motion fit, residual-motion blobs, "
                     "temporal persistence. The first frame has no detections.")
      .def(
          "__init__",
          [](PyFlow* self, nb::handle ctx, double alpha, int iterations, int downscale, double residual_px,
             const std::string& motion, bool use_horizon, int min_area, int max_area, const std::string& flow,
             nb::object pyramid_alpha, nb::object pyramid_iterations, int warps, int levels, double max_elongation,
             double halo_ratio) {
            PyContext& c = nb::cast<PyContext&>(ctx);
            FlowDetectorParams p;
            if (flow != "pyramid" && flow != "single") invalid("flow = '" + flow + "' is not 'pyramid' or 'single'");
            p.flow_method = flow == "pyramid" ? FlowDetectorParams::Flow::pyramid : FlowDetectorParams::Flow::single;
            if (!pyramid_alpha.is_none()) p.pyramid.alpha = nb::cast<double>(pyramid_alpha);
            if (!pyramid_iterations.is_none()) p.pyramid.iterations = nb::cast<int>(pyramid_iterations);
            p.pyramid.warps = warps, p.pyramid.levels = levels;
            p.flow.alpha = alpha, p.flow.iterations = iterations, p.downscale = downscale;
            p.residual_px = residual_px, p.motion = parse_motion(motion), p.use_horizon = use_horizon;
            p.min_area = min_area, p.max_area = max_area, p.max_elongation = max_elongation;
            p.halo_ratio = halo_ratio;
            std::unique_ptr<FlowDetector> det;
            {
              nb::gil_scoped_release unlocked;
              const std::lock_guard<std::mutex> lock(c.mutex);
              det = std::make_unique<FlowDetector>(c.ctx, p);
            }
            new (self) PyFlow{nb::borrow(ctx), &c, std::move(det)};
          },
          "ctx"_a, "alpha"_a = fd.flow.alpha, "iterations"_a = fd.flow.iterations, "downscale"_a = fd.downscale,
          "residual_px"_a = fd.residual_px, "motion"_a = "similarity", "use_horizon"_a = fd.use_horizon,
          "min_area"_a = fd.min_area, "max_area"_a = fd.max_area, "flow"_a = "pyramid", "pyramid_alpha"_a = nb::none(),
          "pyramid_iterations"_a = nb::none(), "warps"_a = fd.pyramid.warps, "levels"_a = fd.pyramid.levels,
          "max_elongation"_a = fd.max_elongation, "halo_ratio"_a = fd.halo_ratio,
          "motion: background model, 'similarity', 'affine' or 'homography'. flow: 'pyramid' (K5, the "
          "default) or 'single' (K4 on the host pre-warp); alpha and "
          "iterations are K4's, pyramid_alpha, pyramid_iterations (per warp), warps and levels K5's; max_elongation: "
          "the longest "
          "blob kept, as the ratio of its principal axes (0: any shape); halo_ratio: a blob near one this many "
          "times stronger whose residual points its way is dropped as its halo (0: off).")
      .def_prop_ro(
          "flow_used",
          [](PyFlow& d) { return d.detector->flow_used() == FlowDetectorParams::Flow::pyramid ? "pyramid" : "single"; },
          "The flow that runs: 'pyramid' (K5) or 'single' (K4 on the host pre-warp).")
      .def("process", &process<PyFlow>, "frame"_a, "Detections of one frame (none for the first).")
      .def_prop_ro(
          "background_motion", [](PyFlow& d) { return d.detector->last_background_motion(); },
          "The last background motion fit, frame k-1 -> k, row-major 2x3 (or 3x3 for homography).")
      .def_prop_ro("horizon", [](PyFlow& d) { return horizon_dict(d.detector->horizon()); });

  m.def(
      "evaluate",
      [](nb::iterable detections, nb::handle truth, double radius, double min_sbr) {
        std::vector<FrameDetections> frames;
        for (nb::handle f : detections) frames.push_back(nb::cast<const FrameDetections&>(f));
        const std::string path = path_of(truth);
        EvalResult r;
        {
          nb::gil_scoped_release unlocked;
          r = evaluate(frames, read_ground_truth(path), radius, min_sbr);
        }
        // The layout of `daa eval --json` (daa.plot draws either).
        nb::dict j;
        j["frames"] = r.frames, j["truth"] = r.truth_count, j["radius"] = radius, j["min_sbr"] = min_sbr;
        nb::list table, as_run, roc;
        for (double tp : {0.97, 0.95, 0.90, 0.80, 0.70, 0.60}) {
          nb::dict row;
          row["tp"] = tp, row["stage1_fp"] = fp_at_tp(r.roc[0], tp), row["stage2_fp"] = fp_at_tp(r.roc[1], tp);
          row["stage3_fp"] = fp_at_tp(r.roc[2], tp);
          table.append(row);
        }
        for (int k = 0; k < 3; ++k) {
          nb::dict a;
          a["stage"] = k + 1, a["tp"] = r.at_default[k].tp_rate, a["fp_per_frame"] = r.at_default[k].fp_per_frame;
          as_run.append(a);
          nb::list points;
          for (const RocPoint& p : r.roc[k]) points.append(nb::make_tuple(p.threshold, p.tp_rate, p.fp_per_frame));
          roc.append(points);
        }
        j["table"] = table, j["as_run"] = as_run, j["roc"] = roc;
        return j;
      },
      "detections"_a, "truth"_a, "radius"_a = 4.0, "min_sbr"_a = 0.0,
      "Scores a sequence of FrameDetections against ground truth (a path: Scene.write_truth's JSON or "
      "data/labels/*.json). Returns what `daa eval --json` writes: frames, truth, radius, min_sbr, table, "
      "as_run, roc (per stage, a list of (threshold, tp_rate, fp_per_frame)).");

  m.def(
      "write_detections",
      [](nb::handle path, nb::iterable detections) {
        std::string text;
        for (nb::handle f : detections) text += detections_json_line(nb::cast<const FrameDetections&>(f)) + "\n";
        const std::string p = path_of(path);
        nb::module_::import_("pathlib").attr("Path")(p).attr("write_text")(text);
      },
      "path"_a, "detections"_a, "Writes FrameDetections as the JSONL file `daa detect` writes (for `daa eval`).");
}

}  // namespace daa::py
