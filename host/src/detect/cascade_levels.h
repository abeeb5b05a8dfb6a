// The cascade's scale pyramid (issue 17), apart from the cascade itself: the reduced copies
// of a frame, the horizon on each level, and the merge of one place's candidates across
// levels into one detection. Internal to the detectors.
#pragma once

#include <cstddef>
#include <opencv2/core.hpp>
#include <vector>

#include "daa/detect.h"
#include "daa/kernels.h"

namespace daa::detail {

/// Level s + 1 of the pyramid from level s (f32, f(I) units): the reduction of SPEC K5 step 3
/// (Gaussian blur of sigma 1, replicate border, then the 2x2 mean to ceil(W/2) x ceil(H/2),
/// replicating the last row and column of an odd size). `level` is f32, or the u8/u16 frame
/// itself with `scale` = 1 / full scale (level 1 straight from the frame).
cv::Mat reduce_level(const cv::Mat& level, double scale = 1.0);

/// Level-`level` pixel coordinate -> level-0 coordinate (level s + 1's pixel x is centred
/// at level s's 2x + 1/2, SPEC K5 step 3).
inline double to_level0(double x, int level) {
  const double s = static_cast<double>(1 << level);
  return s * x + (s - 1) / 2;
}

/// The horizon of level 0 expressed in a level's pixel coordinates.
Horizon horizon_at_level(const Horizon& horizon, int level);

/// One stage 1 candidate of one level, placed in level-0 coordinates.
struct LevelCandidate {
  double x = 0, y = 0;  ///< the candidate's pixel, level-0 coordinates
  int level = 0;
  std::size_t index = 0;  ///< into that level's FrameResult
  double response = 0;
  Polarity polarity = Polarity::bright;
  double reach = 0;  ///< how far its place extends, level pixels (see merge_levels)
};

/// A candidate's reach: three of its fit's widths (the larger), at least K1's half window
/// w + 1/2 and at most K2's suppression radius q, in level pixels.
double place_reach(const Fit& fit, int w, int q);

/// One detection per place across levels: K2's suppression, across scale. Candidates are
/// taken strongest first (K2 response, f(I) units on every level; ties: the finer level); one
/// is dropped when a taken candidate of its polarity on another level lies within the coarser
/// one's reach (reach * 2^level, level-0 pixels: a target's noise-made candidates on finer
/// levels lie on its flanks, within three widths). A target's response peaks on the level
/// where it fits K1's window, so that is the level it is kept on. Within a level, K2 already
/// kept candidates apart. Returns the kept candidates' positions in `all`, bright before
/// dark, each strongest first.
std::vector<std::size_t> merge_levels(const std::vector<LevelCandidate>& all);

}  // namespace daa::detail
