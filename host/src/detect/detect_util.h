// Internal helpers of the detectors (not public API).
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "daa/image.h"

namespace daa::detail {

/// A frame as f(I) in [0, 1] (f32 frames as they are), one channel, owning.
cv::Mat to_float_mat(ConstImageView frame);
/// A read-only cv::Mat header over a u8/u16/f32 view (no copy).
cv::Mat mat_view(ConstImageView frame);

}  // namespace daa::detail
