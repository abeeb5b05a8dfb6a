#include "detect_util.h"

#include "daa/error.h"

namespace daa::detail {

cv::Mat mat_view(ConstImageView f) {
  const int type = f.type == PixelType::u8 ? CV_8UC1 : f.type == PixelType::u16 ? CV_16UC1 : CV_32FC1;
  return cv::Mat(f.height, f.width, type, const_cast<void*>(f.data), f.stride * pixel_size(f.type));
}

cv::Mat to_float_mat(ConstImageView f) {
  if (f.data == nullptr || f.width <= 0 || f.height <= 0)
    throw Error(ErrorCategory::invalid_argument, "frame is empty (" + std::to_string(f.width) + "x" +
                                                     std::to_string(f.height) + ")");
  cv::Mat out;
  mat_view(f).convertTo(out, CV_32F, 1.0 / pixel_scale(f.type));
  return out;
}

}  // namespace daa::detail
