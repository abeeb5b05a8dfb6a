// daa/detect.h - the two detectors of the papers, end to end, as host-side pipelines over the
// kernels: the three-stage cascade (Dey et al. 2011, sections 4.1-4.3) and the optical-flow
// detector (IDAAS, section 2), plus their parts (horizon, assignment, tracker, SVM + LUT) and
// the evaluation against ground truth. Backend-neutral: every kernel runs on the Context the
// detector was given.
#pragma once

#include "daa/export.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "daa/context.h"
#include "daa/image.h"
#include "daa/kernels.h"

namespace daa {

// ---------------------------------------------------------------- detections

/// An axis-aligned box: top-left corner and size, pixels.
struct Box {
  double x = 0, y = 0, w = 0, h = 0;
};

/// What a detection's polarity field says: the K1 map it came from, or "motion" (flow).
enum class DetectionKind : std::uint8_t { bright, dark, motion };
DAA_API const char* to_string(DetectionKind kind);

/// One detection in one frame.
struct Detection {
  double x = 0, y = 0;  ///< centre, pixels
  Box box;
  /// The score of the last stage that kept it: K2 response (stage 1), log-likelihood ratio
  /// (stage 2), track log-likelihood ratio (stage 3); flow: residual motion magnitude (px).
  double score = 0;
  DetectionKind kind = DetectionKind::bright;
  int track_id = -1;     ///< -1 when not on a track
  int track_length = 0;  ///< frames the track has been seen in (0 when not on a track)
  bool moving = false;   ///< the track has moved more than TrackerParams::stationary_px
  int stage = 1;         ///< the highest stage that kept it: 1, 2 or 3
  double response = 0;   ///< stage 1 value (cascade: K2 response; flow: residual magnitude)
  double llr = 0;        ///< stage 2 log-likelihood ratio (cascade only)
  bool above_horizon = true;
  /// Cascade: the scale-pyramid level whose candidate it is (0: the frame itself; level L is
  /// the frame reduced by 2^L along each axis, CascadeParams::scales). Position and box are in frame pixels.
  int level = 0;
};

/// Everything a detector reports for one frame.
/// Time of one stage of a detector's frame.
struct StageTime {
  std::string name;  ///< e.g. "horizon", "morph", "classifier", "tracker"
  double ms = 0;
};

struct FrameDetections {
  int frame = 0;
  int width = 0, height = 0;  ///< frame size
  std::vector<Detection> detections;
  double ms = 0;  ///< wall-clock time of this frame
  /// Where `ms` went, stage by stage in the order they ran: consecutive laps of one clock,
  /// so they add up to `ms`.
  std::vector<StageTime> stages;
};

// ---------------------------------------------------------------- horizon

/// Horizon estimator parameters: per column strip, the sky/ground boundary is the row that
/// best splits the strip's row means into two classes; a RANSAC line through those points is
/// the horizon, raised to the strips' own steps where the ground rises above it (the skyline).
struct HorizonParams {
  int strips = 32;             ///< column strips, [4, 4096]
  double min_contrast = 0.05;  ///< sky/ground mean difference (f units) a strip needs
  double inlier_px = 0.0;      ///< RANSAC inlier distance; 0: 1% of the height (>= 2 px)
  double min_inliers = 0.5;    ///< fraction of strips on the line for a horizon to exist
  int margin = 0;              ///< rows above the line also masked as ground
  /// The skyline, as a fraction of the height, [0, 1]: a strip whose step lies above the
  /// line by more than the inlier distance and at most this much is ground from its step
  /// (a hill, a tree line); where no straight line fits, the strip steps within this distance
  /// of the last horizon's line are the skyline alone (a rolling horizon; without a last
  /// horizon, none: cloud edges also step). 0 (default): the straight line only. Off by
  /// default because it did not pay on the real clips: at 0.15, held out (scripts/train_models,
  /// 2026-12-22), visible stage 3 FP/frame 0.212 -> 0.215 (V_AIRPLANE_001 TP 71 -> 76 %) and
  /// IR 0.075 -> 0.137 (lines fitted on IR cloud banks, raised to cloud edges).
  double skyline_rise = 0.0;
};

/// An estimated horizon. Rows at or below row(x) are ground: the line intercept + slope x,
/// raised to the skyline where the ground rises above it.
struct DAA_API Horizon {
  bool found = false;  ///< false: no horizon in view (everything is sky)
  double intercept = 0;
  double slope = 0;
  /// The top ground row of each column strip where the line does not hold (NaN where it
  /// does); strip i spans columns [i w / n, (i + 1) w / n) of a frame `skyline_width` wide.
  /// Empty: the line alone.
  std::vector<double> skyline;
  double skyline_width = 0;
  /// false: no straight line fits; the skyline alone is the horizon, and the line (its
  /// strips' least-squares line) holds only in strips without a step.
  bool line_fits = true;
  double row(double x) const {
    const double line = intercept + slope * x;
    if (skyline.empty() || !(skyline_width > 0)) return line;
    const double n = static_cast<double>(skyline.size());
    const double at = skyline[static_cast<std::size_t>(std::clamp(std::floor(x * n / skyline_width), 0.0, n - 1))];
    if (std::isnan(at)) return line;
    return line_fits ? std::min(line, at) : at;
  }
};

/// Estimates the horizon of a frame (any pixel type). `last`: the sequence's last estimate
/// (found or not), which a rolling skyline needs (HorizonParams::skyline_rise).
DAA_API Horizon estimate_horizon(ConstImageView frame, const HorizonParams& params = {}, const Horizon& last = {});
/// The mask both detectors use: u8, 255 above the horizon (sky, searched), 0 at or below
/// it (and `margin` rows above it). All 255 when no horizon was found.
DAA_API HostImage horizon_mask(const Horizon& horizon, int width, int height, int margin = 0);

// ---------------------------------------------------------------- assignment

/// Assignment on a rows x cols cost matrix (row-major; any shape). Entries that are +infinity
/// are forbidden pairings. Among the assignments with the most allowed pairings, returns one
/// of minimum total cost: per row, the column it gets or -1. Hungarian algorithm (shortest
/// augmenting paths with potentials), O(n^2 m) for n = min(rows, cols).
DAA_API std::vector<int> solve_assignment(const std::vector<double>& cost, int rows, int cols);

// ---------------------------------------------------------------- tracker (stage 3)

/// Tracker parameters (all in pixels and frames).
struct TrackerParams {
  double gate_px = 25.0;        ///< search radius around a target's predicted position
  double position_sigma = 3.0;  ///< position error of a pairing (Gaussian), pixels
  /// A pairing further than this many sigmas from the prediction costs more than missing
  /// the target for a frame: the target coasts instead of following clutter.
  double miss_sigmas = 3.0;
  double descriptor_weight = 1.0;  ///< weight of descriptor similarity in the pairing LLR
  int min_track_length = 10;       ///< frames seen before a target is declared (paper: 10)
  int max_missed = 5;              ///< frames a target may go unseen before it is dropped (shorter than 3: none)
  /// Stationary removal: a track whose last `stationary_frames` sightings lie within this
  /// many pixels of its latest one is a dead pixel or dust; the site is suppressed from then
  /// on. A track is "moving" (and may be declared) when it moved more than this over its
  /// last few sightings (or since birth, while younger): as many as its own speed needs to
  /// cover its position step four times, from 5 to `moving_frames`.
  double stationary_px = 1.0;
  int stationary_frames = 20;
  int moving_frames = 20;
  double dead_pixel_radius = 2.0;  ///< detections this close to a listed dead pixel are dropped
};

/// What the tracker is given for one detection.
struct TrackInput {
  double x = 0, y = 0;
  std::vector<double> descriptor;  ///< standardised descriptor (may be empty)
  double llr = 0;                  ///< stage 2 evidence
  /// False: stage 2 rejected it. Such a detection never starts a track, but may continue an
  /// established one (>= 3 frames): targets intermittently below the stage 2 threshold stay
  /// tracked (Dey et al. 2011, section 6), for at most TrackerParams::max_missed such
  /// sightings in a row.
  bool primary = true;
  /// The detection's position step in frame pixels: 2^level on the cascade's scale pyramid
  /// (1: the frame's own grid). Its pairing error, and the sightings over which a target must
  /// be seen to move (or not), scale with it: a coarse level moves in steps of 2^level.
  double quantum = 1;
};

/// What it says about it.
struct TrackOutput {
  int track_id = -1;  ///< -1: dropped (dead pixel / stationary)
  int track_length = 0;
  /// The track is a target: long enough, has moved more than stationary_px, not stationary.
  bool declared = false;
  double track_llr = 0;  ///< accumulated evidence of the track
  bool moving = false;   ///< moved more than stationary_px since it was born
};

/// Multi-target tracker: constant-velocity prediction, gating, pairing log-likelihoods of
/// position and descriptor similarity, Hungarian assignment, track birth and death, dead
/// pixel / dust removal.
class DAA_API Tracker {
 public:
  explicit Tracker(const TrackerParams& params = {}, std::vector<Point> dead_pixels = {});
  /// One frame's detections; returns one output per input, in order.
  std::vector<TrackOutput> update(const std::vector<TrackInput>& detections);
  /// The same, with the camera's motion since the last frame: the background moved by
  /// (camera_dx, camera_dy) px in the image. Every target's prediction moves with it, so
  /// velocities are relative to the background and a shaking or panning camera does not break
  /// tracks. The stationary and moving tests stay in image pixels (a dead pixel does not move
  /// with the scene).
  std::vector<TrackOutput> update(const std::vector<TrackInput>& detections, double camera_dx, double camera_dy);
  /// Live targets (for drawing): id, and the trail of positions.
  struct Track {
    int id = 0;
    std::vector<std::array<double, 2>> trail;
    bool declared = false;
    bool stationary = false;
  };
  std::vector<Track> tracks() const;
  const TrackerParams& params() const { return params_; }

 private:
  struct State {
    int id = 0;
    double x = 0, y = 0, vx = 0, vy = 0;
    std::vector<double> descriptor;  ///< running mean of the paired descriptors
    std::vector<std::array<double, 2>> trail;
    int length = 0, missed = 0;
    double llr = 0;
    double x0 = 0, y0 = 0, max_excursion = 0;  ///< for stationary detection
    double quantum = 1;                        ///< the latest sighting's TrackInput::quantum
    int weak = 0;                              ///< consecutive sightings stage 2 rejected
    bool stationary = false;
  };
  TrackerParams params_;
  std::vector<Point> dead_;
  std::vector<State> live_;
  int next_id_ = 0;
  std::vector<std::array<double, 3>> stationary_sites_;  ///< x, y, radius of removed sites
  void drop_dead(std::vector<bool>& dropped, const std::vector<TrackInput>& d) const;
};

// ---------------------------------------------------------------- stage 2: SVM + LUT

/// Look-up table from SVM decision value x to log-likelihood ratio l(x) = log p+(x)/p-(x),
/// from Gaussian-kernel densities of the two classes with the smallest bandwidth (on a
/// doubling ladder) that makes l monotonically non-decreasing.
class DAA_API ScoreLut {
 public:
  ScoreLut() = default;
  /// Builds from the training decision values of positives and negatives (each non-empty).
  static ScoreLut build(const std::vector<double>& positives, const std::vector<double>& negatives, int bins = 256);
  double llr(double x) const;  ///< linear interpolation, clamped at the ends
  double lo() const { return lo_; }
  double hi() const { return hi_; }
  double bandwidth() const { return bandwidth_; }
  const std::vector<double>& table() const { return table_; }
  /// For serialisation.
  static ScoreLut from_table(double lo, double hi, double bandwidth, std::vector<double> table);

 private:
  double lo_ = 0, hi_ = 1, bandwidth_ = 0;
  std::vector<double> table_;
};

/// The stage 2 model: descriptor standardisation + RBF SVM (OpenCV) + LUT.
class DAA_API CascadeModel {
 public:
  CascadeModel();
  ~CascadeModel();
  CascadeModel(CascadeModel&&) noexcept;
  CascadeModel& operator=(CascadeModel&&) noexcept;
  /// Trains on descriptors (19 values each) with labels (true: target). Both classes needed.
  static CascadeModel train(const std::vector<std::array<double, kDescriptorSize>>& descriptors,
                            const std::vector<bool>& labels, std::uint64_t seed = 1);
  /// Writes PATH (JSON: standardisation, LUT, training summary) and PATH's stem + ".svm.yml".
  void save(const std::string& path) const;
  /// Reads what save() wrote; daa::Error (io) naming the file when unreadable.
  static CascadeModel load(const std::string& path);
  bool trained() const;
  /// Standardised features of a descriptor (what the SVM and the tracker see).
  std::vector<double> features(const std::array<double, kDescriptorSize>& descriptor) const;
  /// Signed distance to the boundary (positive: target side).
  double decision(const std::array<double, kDescriptorSize>& descriptor) const;
  /// LUT(decision(d)).
  double llr(const std::array<double, kDescriptorSize>& descriptor) const;
  const ScoreLut& lut() const;
  /// CascadeParams::scales of the stage 1 it was trained on (the file's stage1.scales, which
  /// `daa train` writes); 0 where the file does not say.
  int trained_scales() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ---------------------------------------------------------------- the cascade

/// The cascade's horizon parameters: HorizonParams{} with an 8 px margin, `daa detect`'s
/// default (held out on the real clips, 8 does best of 0-32: docs/DETECTORS.md).
inline HorizonParams cascade_horizon_defaults() {
  HorizonParams h;
  h.margin = 8;
  return h;
}

/// Cascade parameters.
struct CascadeParams {
  MorphParams morph;
  SelectParams select{0.02, 7, 200};
  FitParams fit;
  bool use_horizon = true;
  HorizonParams horizon = cascade_horizon_defaults();
  int horizon_every = 10;  ///< re-estimate the horizon every n frames
  double p_min = 0.0;      ///< stage 2 keeps candidates with LLR >= p_min
  TrackerParams tracker;
  std::vector<Point> dead_pixels;  ///< known dead pixels (never detections)
  /// Scale pyramid: stage 1 (K1 -> K2 -> K3) also runs on `scales - 1` reduced copies of the
  /// frame (SPEC K5 step 3's reduction, each level half the size of the one before, as f(I)
  /// in f32), so a target up to about (2w + 1) * 2^(scales - 1) px fits K1's window on some
  /// level. Candidates at one place on several levels become one detection, the strongest
  /// (a target's K2 response peaks on the level where it fits the window; there its
  /// descriptor is a small target's). 1: the frame alone (the paper's setting; the output is
  /// that of the cascade without a pyramid). [1, 8], capped by the frame size (SPEC K5's
  /// level count: no level under 16 px).
  int scales = 1;
  /// Stage 3 predicts each target with the camera's motion since the last frame: the global
  /// shift of the frame's content (Lucas-Kanade, coarse to fine, on a copy at most 192 px wide:
  /// the first pyramid level that small, else block means), passed to Tracker::update where it
  /// reaches 1 px (camera_shift() reports every estimate). false: the paper's tracker, in image
  /// pixels. Held out on the real clips it lifts the shaking camera's clip (docs/DETECTORS.md).
  bool camera_motion = true;
};

/// The three-stage cascade. Takes frames one by one (same size and type throughout).
class DAA_API CascadeDetector {
 public:
  /// `model` may be untrained: then stage 2 keeps every candidate (llr = 0).
  CascadeDetector(Context& context, CascadeModel model, const CascadeParams& params = {});
  ~CascadeDetector();
  CascadeDetector(CascadeDetector&&) noexcept;
  /// Every stage 1 candidate of the frame, each marked with the highest stage that kept it.
  FrameDetections process(ConstImageView frame);
  /// The stage 1 candidates and their fits of the last frame (for training).
  const FrameResult& last_stage1() const;
  const Horizon& horizon() const;
  const Tracker& tracker() const;
  /// CascadeParams::camera_motion: the shift (x, y) of the last frame's content against the
  /// frame before, in frame pixels; (0, 0) on the first frame or with camera_motion off.
  std::array<double, 2> camera_shift() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ---------------------------------------------------------------- the flow detector

/// The flow detector's horizon parameters: HorizonParams{} with a 6 px margin.
inline HorizonParams flow_horizon_defaults() {
  HorizonParams h;
  h.margin = 6;
  return h;
}

/// Flow detector parameters.
struct DAA_API FlowDetectorParams {
  /// The flow between consecutive frames: K5 (coarse-to-fine with warping, which carries the
  /// background's motion itself), or K4 on the previous frame pre-warped on the host by the
  /// last background fit (single scale: K4 only measures ~2 px). Every backend runs both.
  enum class Flow : std::uint8_t { pyramid, single };
  Flow flow_method = Flow::pyramid;
  /// K5's parameters for `pyramid` (SPEC's defaults: fewer warps or sweeps leave the flow
  /// of weak texture unconverged, and the background fit then misses by 0.5-1 px).
  PyramidFlowParams pyramid;
  FlowParams flow{0.02, 60};  ///< K4's parameters for `single`
  int downscale = 1;          ///< run K4 on frames reduced by this factor (1, 2, 4)
  double ransac_px = 0.5;     ///< RANSAC reprojection threshold of the background fit
  /// Background motion model: a similarity (shift, roll, zoom: what a camera in flight
  /// mostly does, and it extrapolates well into textureless sky), a full affine, or a
  /// homography (strong perspective).
  enum class Motion : std::uint8_t { similarity, affine, homography };
  Motion motion = Motion::similarity;
  int grid = 16;  ///< background fit samples one flow vector per grid cell
  /// ...at the pixel of most gradient, above this (f(I) units per px; below it the flow is
  /// smoothing, not data). < 0: 0.02 with K4; 0.008 (twice the sensor noise) with K5, whose
  /// coarse levels measure weak texture (0.02 leaves only the horizon of a synthetic sky).
  double sample_gradient = -1;
  double residual_px = 0.6;  ///< residual motion magnitude threshold, pixels per frame
  /// A blob is an object only where its peak residual reaches this (hysteresis: residual_px
  /// draws the blob, this decides it). < 0: 1.0 with K5, whose flow on textured cloud at
  /// 5-10 px/frame of background motion errs by up to ~0.95 px in small patches (measured on
  /// the synthesiser's moving camera; every planted target peaked at >= 4 px), residual_px
  /// with K4.
  double residual_core_px = -1;
  /// Residual motion counts only where the gradient, smoothed over sigma 1.5 px, exceeds
  /// this (f(I) units per px): K5 interpolates a flow into untextured sky that is no
  /// measurement. < 0: 0.01 with K5, 0 (everywhere) with K4.
  double motion_gradient = -1;
  int open_px = 1;      ///< morphological opening radius (0: none)
  int close_px = 2;     ///< morphological closing radius (0: none)
  int min_area = 3;     ///< smallest blob kept, pixels (at K4 resolution)
  int max_area = 2000;  ///< largest blob kept
  /// Largest blob elongation kept: the ratio of its principal axes (from its second
  /// moments). A target's residual is compact; a strip along a cloud's rim or the frame's
  /// edge is not. 0: any shape.
  double max_elongation = 3.0;
  /// A blob within halo_px (frame pixels) of one whose peak is halo_ratio times its own, its
  /// mean residual pointing the same way (cosine >= 0.8), is that blob's halo: K5's
  /// smoothness carries a fast target's motion into the texture around it (a cloud edge
  /// 17-29 px from a target moving 9.4 px/frame against the background read 4 px of raw
  /// residual, 1.0-1.4 px across the edge, for 4 frames; seed 16844030754894555221).
  /// halo_ratio 0: off.
  double halo_ratio = 4.0;
  double halo_px = 32.0;
  bool use_horizon = true;
  /// The horizon's estimate; its `margin` (here 6 px by default) counts blobs whose centre is
  /// that close above the line as ground: the sky/ground edge is the frame's strongest, and
  /// the flow across it misses by ~1 px in the rows just above it.
  HorizonParams horizon = flow_horizon_defaults();
  int horizon_every = 10;      ///< estimated every this many frames, carried by the background motion between
  bool below_horizon = false;  ///< also report objects below the horizon (stage 1 only)
  int persist_frames = 3;      ///< temporal filter: seen in this many of the last window
  int persist_window = 5;
  double persist_px = 6.0;  ///< association radius of the temporal filter (per frame)
};

/// The IDAAS-style optical-flow detector. Detections of the first frame are empty (K4 needs
/// two frames). Stage 1: residual-motion blobs; stage 3: those that persist.
class DAA_API FlowDetector {
 public:
  FlowDetector(Context& context, const FlowDetectorParams& params = {});
  ~FlowDetector();
  FlowDetector(FlowDetector&&) noexcept;
  FrameDetections process(ConstImageView frame);
  /// The last background motion fit, frame k-1 -> k, row-major: 2x3 (similarity, affine) or
  /// 3x3 (homography).
  std::vector<double> last_background_motion() const;
  /// The flow the detector runs: params.flow_method (every backend runs K5 and K4).
  FlowDetectorParams::Flow flow_used() const;
  /// Empty: kept from when a backend without K5 ran `single` and said so here.
  const std::string& flow_note() const;
  const Horizon& horizon() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ---------------------------------------------------------------- evaluation

/// One ground-truth target in one frame.
struct TruthEntry {
  int frame = 0;
  int id = 0;
  double x = 0, y = 0;
  Box box;         ///< w = h = 0: a point target (match by radius)
  double sbr = 0;  ///< signal-to-background ratio when known (synthetic), else 0
};

/// Ground truth of a sequence.
struct GroundTruth {
  int frames = 0;
  int width = 0, height = 0;
  std::vector<TruthEntry> truth;
};

/// Reads ground truth JSON: daa's synth truth (write_truth_json) or data/labels/*.json.
DAA_API GroundTruth read_ground_truth(const std::string& path);
/// Reads a detections JSONL file (what `daa detect` writes).
DAA_API std::vector<FrameDetections> read_detections(const std::string& path);
/// Reads a JSON list of [x, y] pixel positions (`daa detect --dead-pixels`); daa::Error (io)
/// naming the file and the entry that is no pair of ints.
DAA_API std::vector<Point> read_dead_pixels(const std::string& path);
/// One detections line (no newline).
DAA_API std::string detections_json_line(const FrameDetections& frame);

/// One operating point of a stage.
struct RocPoint {
  double threshold = 0;
  double tp_rate = 0;       ///< fraction of truth entries matched
  double fp_per_frame = 0;  ///< unmatched detections per frame
};

/// Evaluation of one detections file against truth.
struct EvalResult {
  int frames = 0;
  int truth_count = 0;
  /// ROC of each stage: stage 1 swept on `response`, stage 2 on `llr` (over all stage 1
  /// candidates; empty when no model ran), stage 3 on the minimum track length (over the
  /// detections on moving tracks; empty when nothing was tracked).
  std::array<std::vector<RocPoint>, 3> roc;
  std::array<RocPoint, 3> at_default;  ///< each stage as the detector ran it
};

/// Matching: a detection matches a truth entry of its frame when its centre lies within
/// `radius` px of the truth centre or inside the truth box grown by `radius`.
/// Truth entries with 0 < sbr < min_sbr are "don't care": not counted, and detections on
/// them are not false positives. Throws daa::Error when the detections do not fit the truth
/// (a frame index past its end, a different frame size).
DAA_API EvalResult evaluate(const std::vector<FrameDetections>& detections, const GroundTruth& truth,
                            double radius = 4.0, double min_sbr = 0.0);
/// The lowest FP/frame among a stage's operating points with TP rate >= tp_rate (< 0: the
/// stage never reaches it).
DAA_API double fp_at_tp(const std::vector<RocPoint>& roc, double tp_rate);

}  // namespace daa
