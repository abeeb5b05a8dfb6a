#include "detect_util.h"

#include "daa/error.h"

namespace daa::detail {

cv::Mat mat_view(ConstImageView f) {
  const int type = f.type == PixelType::u8 ? CV_8UC1 : f.type == PixelType::u16 ? CV_16UC1 : CV_32FC1;
  return cv::Mat(f.height, f.width, type, const_cast<void*>(f.data), f.stride * pixel_size(f.type));
}

cv::Mat to_float_mat(ConstImageView f) {
  if (f.data == nullptr || f.width <= 0 || f.height <= 0)
    throw Error(ErrorCategory::invalid_argument,
                "frame is empty (" + std::to_string(f.width) + "x" + std::to_string(f.height) + ")");
  cv::Mat out;
  mat_view(f).convertTo(out, CV_32F, 1.0 / pixel_scale(f.type));
  return out;
}

void apply_tracks(std::vector<Detection>& detections, const std::vector<std::size_t>& input_of,
                  const std::vector<TrackOutput>& tracked, bool score_from_track) {
  for (std::size_t k = 0; k < tracked.size(); ++k) {
    Detection& d = detections[input_of[k]];
    d.track_id = tracked[k].track_id;
    d.track_length = tracked[k].track_length;
    d.moving = tracked[k].moving;
    if (tracked[k].declared) {
      d.stage = 3;
      if (score_from_track) d.score = tracked[k].track_llr;
    }
  }
}

}  // namespace daa::detail
