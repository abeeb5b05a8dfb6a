// daa/synth.h - deterministic synthetic sky scenes with small aircraft and ground truth.
//
// Geometry. Pixel centres sit at integer (x, y), x right, y down. The background (sky,
// clouds, ground) lives in world coordinates, which are frame 0's pixel coordinates. The
// camera maps a background point p of frame k to T(p) = R(camera_rotation) (p - c) + c +
// (camera_dx, camera_dy) in frame k+1, with c = ((W-1)/2, (H-1)/2) and R(a) = [[cos a,
// -sin a], [sin a, cos a]] (positive a turns clockwise on screen, y being down). So the true
// background flow from any frame to the next is the same field, T(p) - p. Targets move in
// frame coordinates: target i is at (x + k vx, y + k vy) in frame k, in front of everything.
//
// Intensities are computed in f(I) units ([0, 1]) and quantised last: u8 round(255 f),
// u16 round(65535 f), f32 f, all clamped to [0, 1].
#pragma once

#include "daa/export.h"

#include <cstdint>
#include <string>
#include <vector>

#include "daa/image.h"
#include "daa/kernels.h"

namespace daa {

/// One planted aircraft.
struct SynthTarget {
  enum class Shape : std::uint8_t { blob, wing };
  Shape shape = Shape::blob;
  Polarity polarity = Polarity::dark;  ///< dark on bright sky, or bright (e.g. sunlit, IR)
  double x = 0, y = 0;                 ///< centre in frame 0, pixels
  double vx = 0, vy = 0;               ///< motion per frame, pixels
  double sigma = 1.5;                  ///< blob size (wing: half-span / 3), pixels, [0.3, 32]
  /// Signal-to-background ratio (SPEC eq. 3), [1, 10]: the rendered peak deviation from the
  /// noise-free local background b is (sbr - 1) b, brighter or darker by polarity.
  double sbr = 1.3;
  double angle = 0.0;  ///< wing only: roll of the wing line, radians
};

/// A scene description. Everything is deterministic from `seed`.
struct DAA_API SynthConfig {
  int width = 4096;  ///< [1, 65536], width x height at most 16 MP (2^24 pixels)
  int height = 3000;
  PixelType type = PixelType::u8;
  std::uint64_t seed = 1;
  int frames = 1;             ///< [1, 100000]
  double horizon = 0.8;       ///< horizon row at the centre column as a fraction of the height
                              ///< ([0, 10]; >= 1: no ground)
  double horizon_tilt = 0.0;  ///< horizon slope, rows per column, [-10, 10]
  double clouds = 0.5;        ///< cloud cover strength in [0, 1]
  double noise = 0.004;       ///< Gaussian sensor noise sigma, f(I) units, [0, 0.5]
  int dead_pixels = 8;        ///< stuck-high or stuck-low pixels, same in every frame, [0, 10000]
  double camera_dx = 0.0;     ///< background shift per frame, pixels (moving camera), [-1000, 1000]
  double camera_dy = 0.0;
  double camera_rotation = 0.0;  ///< background rotation per frame, radians, [-0.5, 0.5]
  /// Planted when `target_list` is empty: random targets, [0, 1000]. They start above the
  /// horizon, at least 16 px from the borders (less on tiny frames) and 24 px apart, and
  /// stay in the sky for the whole sequence where possible; 2/3 are blobs (sigma in
  /// [0.8, 1.8]), 1/3 wings (half-span in [1.5, 2.4] px: a wing longer than K1's window
  /// 2w+1 = 5 is by design not a K1 detection); 2/3 dark; SBR uniform in
  /// [kRandomSbrMin, kRandomSbrMax] (bright ones capped so the peak stays below full scale);
  /// speed uniform in [0.5, 3] px per frame.
  int targets = 6;
  std::vector<SynthTarget> target_list;  ///< explicit targets (used when non-empty), [0, 1000]
};

/// SBR range of random targets: from about 1 dB (the paper's 95 % detection limit) up.
inline constexpr double kRandomSbrMin = 1.12;
inline constexpr double kRandomSbrMax = 1.35;
/// Largest frame the generator makes, in pixels (16 MP).
inline constexpr long long kSynthMaxPixels = 1LL << 24;

/// Ground truth of one target in one frame.
struct SynthTruth {
  int frame = 0;
  int id = 0;
  double x = 0, y = 0;
  double sbr = 0;
  Polarity polarity = Polarity::dark;
  SynthTarget::Shape shape = SynthTarget::Shape::blob;
  bool visible = true;        ///< inside the frame and above the horizon (in_frame && above_horizon)
  bool in_frame = true;       ///< centre inside [0, W-1] x [0, H-1]
  bool above_horizon = true;  ///< centre on sky, not ground
  double background = 0;      ///< noise-free local background b at the centre, f(I) units
};

/// A generated sequence.
struct DAA_API SynthScene {
  SynthConfig config;
  std::vector<SynthTarget> targets;  ///< what was planted (the random ones resolved)
  std::vector<HostImage> frames;     ///< empty after plan_synth(); see render_frame()
  std::vector<SynthTruth> truth;     ///< one entry per target per frame (frame-major)
  std::vector<Point> dead_pixels;
  std::vector<bool> dead_pixel_high;  ///< dead_pixels[i] is stuck at full scale (else at 0)

  /// The horizon row at column x of frame 0 (rows at or below it are ground).
  double horizon_row(double x) const;
  /// The same in frame k (the camera moves the horizon); NaN once the camera has turned
  /// the ground away from the bottom of the frame (more than 90 degrees).
  double horizon_row(double x, int frame) const;
  /// True when pixel position (x, y) of frame k shows ground.
  bool is_ground(double x, double y, int frame = 0) const;
  /// True flow from frame k to k+1 at (x, y) of the background (camera motion), pixels.
  void background_flow(double x, double y, double& u, double& v) const;
  /// u8 mask of frame k: 255 on sky, 0 on ground (a K2 mask).
  HostImage sky_mask(int frame = 0) const;
  /// Renders frame k (0 <= k < config.frames) without keeping it; deterministic, so equal
  /// to frames[k] of synthesize().
  HostImage render_frame(int frame) const;
};

/// Validates the configuration, resolves random targets, dead pixels and ground truth, and
/// renders nothing (frames stays empty): for sequences too long to hold in memory.
/// Throws daa::Error naming the field ("config.width = 0 is outside [1, 65536]").
DAA_API SynthScene plan_synth(const SynthConfig& config);

/// Generates a scene; throws daa::Error on a bad configuration (also when all frames would
/// need more than 4 GiB: use plan_synth() and render_frame() then).
DAA_API SynthScene synthesize(const SynthConfig& config);

/// Writes the scene's ground truth (config, targets, per-frame positions, dead pixels,
/// camera motion and the true flow model) as JSON, completely or not at all. `frame_files`,
/// if given (one name per frame), is recorded with each frame.
DAA_API void write_truth_json(const std::string& path, const SynthScene& scene,
                              const std::vector<std::string>& frame_files = {});

}  // namespace daa
