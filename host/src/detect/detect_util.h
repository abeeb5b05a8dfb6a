// Internal helpers of the detectors (not public API).
#pragma once

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "daa/detect.h"
#include "daa/image.h"

namespace daa::detail {

/// A frame as f(I) in [0, 1] (f32 frames as they are), one channel, owning.
cv::Mat to_float_mat(ConstImageView frame);
/// A read-only cv::Mat header over a u8/u16/f32 view (no copy).
cv::Mat mat_view(ConstImageView frame);

/// A detector frame's stage times as consecutive laps of one clock (FrameDetections::stages):
/// lap(out, name) records the time since the previous lap; with `already_ms` (time the
/// stage reported itself, e.g. the pipeline's stages) only the rest of the lap is recorded.
class StageClock {
 public:
  void lap(FrameDetections& out, const char* name, double already_ms = 0) {
    const auto now = std::chrono::steady_clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - last_).count();
    last_ = now;
    total_ms_ += ms;
    out.stages.push_back({name, std::max(0.0, ms - already_ms)});
  }
  /// The laps so far, start to last lap.
  double total() const { return total_ms_; }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
  double total_ms_ = 0;
};

/// Copies the tracker's verdicts back onto the detections it was fed: tracked[k] belongs to
/// detections[input_of[k]]. A declared track promotes its detection to stage 3; with
/// score_from_track its score becomes the track's accumulated evidence.
void apply_tracks(std::vector<Detection>& detections, const std::vector<std::size_t>& input_of,
                  const std::vector<TrackOutput>& tracked, bool score_from_track);

}  // namespace daa::detail
