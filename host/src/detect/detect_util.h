// Internal helpers of the detectors (not public API).
#pragma once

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

/// Copies the tracker's verdicts back onto the detections it was fed: tracked[k] belongs to
/// detections[input_of[k]]. A declared track promotes its detection to stage 3; with
/// score_from_track its score becomes the track's accumulated evidence.
void apply_tracks(std::vector<Detection>& detections, const std::vector<std::size_t>& input_of,
                  const std::vector<TrackOutput>& tracked, bool score_from_track);

}  // namespace daa::detail
