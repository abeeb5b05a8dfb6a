// daa/synth.h - deterministic synthetic sky scenes with small aircraft and ground truth.
#pragma once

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
  double sigma = 1.5;                  ///< blob size (wing: half-span / 3), pixels
  double sbr = 1.3;                    ///< signal-to-background ratio (SPEC eq. 3)
};

/// A scene description. Everything is deterministic from `seed`.
struct SynthConfig {
  int width = 4096;
  int height = 3000;
  PixelType type = PixelType::u8;
  std::uint64_t seed = 1;
  int frames = 1;
  double horizon = 0.8;        ///< horizon row as a fraction of the height (>= 1: no ground)
  double horizon_tilt = 0.0;   ///< horizon slope, rows per column
  double clouds = 0.5;         ///< cloud cover strength in [0, 1]
  double noise = 0.004;        ///< Gaussian sensor noise sigma, f(I) units
  int dead_pixels = 8;         ///< stuck-high or stuck-low pixels, same in every frame
  double camera_dx = 0.0;      ///< background shift per frame, pixels (moving camera)
  double camera_dy = 0.0;
  double camera_rotation = 0.0;  ///< background rotation per frame, radians
  int targets = 6;             ///< planted when `target_list` is empty: random targets
  std::vector<SynthTarget> target_list;  ///< explicit targets (used when non-empty)
};

/// Ground truth of one target in one frame.
struct SynthTruth {
  int frame = 0;
  int id = 0;
  double x = 0, y = 0;
  double sbr = 0;
  Polarity polarity = Polarity::dark;
  SynthTarget::Shape shape = SynthTarget::Shape::blob;
  bool visible = true;  ///< inside the frame and above the horizon
};

/// A generated sequence.
struct SynthScene {
  SynthConfig config;
  std::vector<SynthTarget> targets;  ///< what was planted (the random ones resolved)
  std::vector<HostImage> frames;
  std::vector<SynthTruth> truth;     ///< one entry per target per frame
  std::vector<Point> dead_pixels;
  /// The horizon row at column x (rows at or below it are ground).
  double horizon_row(double x) const;
  /// True flow from frame k to k+1 at (x, y) of the background (camera motion), pixels.
  void background_flow(double x, double y, double& u, double& v) const;
};

/// Generates a scene; throws daa::Error on a bad configuration.
SynthScene synthesize(const SynthConfig& config);

/// Writes the scene's ground truth (config, targets, per-frame positions, dead pixels,
/// camera motion) as JSON.
void write_truth_json(const std::string& path, const SynthScene& scene);

}  // namespace daa
