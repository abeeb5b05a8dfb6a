#include "daa/image.h"

#include <cstring>
#include <string>

#include "daa/error.h"
#include "validate.h"

namespace daa {

std::size_t pixel_size(PixelType type) {
  switch (type) {
    case PixelType::u8:
      return 1;
    case PixelType::u16:
      return 2;
    case PixelType::f32:
      return 4;
  }
  throw Error(ErrorCategory::invalid_argument,
              "pixel type " + std::to_string(static_cast<int>(type)) + " is unknown (u8, u16, f32)");
}

const char* to_string(PixelType type) {
  switch (type) {
    case PixelType::u8:
      return "u8";
    case PixelType::u16:
      return "u16";
    case PixelType::f32:
      return "f32";
  }
  return "unknown";
}

double pixel_scale(PixelType type) {
  switch (type) {
    case PixelType::u8:
      return 255.0;
    case PixelType::u16:
      return 65535.0;
    case PixelType::f32:
      return 1.0;
  }
  return 1.0;
}

HostImage::HostImage(PixelType type, int width, int height) : type_(type), width_(width), height_(height) {
  detail::check_size("width", width, "height", height);
  bytes_.assign(pixel_size(type) * static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0);
}

void copy_image(ConstImageView src, ImageView dst) {
  detail::check_view("src", src);
  detail::check_view("dst", dst);
  if (src.type != dst.type || src.width != dst.width || src.height != dst.height)
    throw Error(ErrorCategory::invalid_argument,
                "copy_image: dst is " + detail::describe(dst) + ", must match src " + detail::describe(src));
  const std::size_t row_bytes = pixel_size(src.type) * static_cast<std::size_t>(src.width);
  const std::size_t ps = pixel_size(src.type);
  for (int y = 0; y < src.height; ++y)
    std::memcpy(static_cast<unsigned char*>(dst.data) + y * dst.stride * ps,
                static_cast<const unsigned char*>(src.data) + y * src.stride * ps, row_bytes);
}

}  // namespace daa
