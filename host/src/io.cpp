// host/src/io.cpp - image files through OpenCV; colour to grey by BT.601 luma.
#include <unistd.h>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daa/error.h"
#include "daa/io.h"
#include "validate.h"

namespace daa {

namespace {
int cv_depth(PixelType t) {
  switch (t) {
    case PixelType::u8:
      return CV_8U;
    case PixelType::u16:
      return CV_16U;
    case PixelType::f32:
      return CV_32F;
  }
  return CV_8U;
}
}  // namespace

std::string image_format(const std::string& path) {
  unsigned char b[8] = {};
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return "";
  const std::size_t n = std::fread(b, 1, sizeof b, f);
  std::fclose(f);
  if (n >= 8 && std::memcmp(b, "\x89PNG\r\n\x1a\n", 8) == 0) return "png";
  if (n >= 4 && (std::memcmp(b, "II*\0", 4) == 0 || std::memcmp(b, "MM\0*", 4) == 0)) return "tiff";
  if (n >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) return "jpeg";
  if (n >= 2 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6') return "pnm";
  return "";
}

ImageInfo check_image_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw Error(ErrorCategory::io, "cannot read image '" + path + "': no such file");
  const ImageInfo info = read_image_info(path);
  const std::string announced =
      "its header announces " + std::to_string(info.width) + "x" + std::to_string(info.height) + " pixels";
  if (info.width < 1 || info.width > detail::kMaxSide || info.height < 1 || info.height > detail::kMaxSide ||
      info.width * info.height > detail::kMaxPixels)
    throw Error(ErrorCategory::io, "cannot read image '" + path + "': " + announced + "; read_image takes 1 to " +
                                       std::to_string(detail::kMaxSide) + " per side and at most " +
                                       std::to_string(detail::kMaxPixels) + " pixels");
  // Sides of at most 2^16 and channels of at most 2^16: no overflow.
  const long long decoded = info.width * info.height * info.channels * info.bytes_per_sample;
  if (decoded > kMaxImageDecodeBytes)
    throw Error(ErrorCategory::io,
                "cannot read image '" + path + "': " + announced + " of " + std::to_string(info.channels) +
                    " channel(s) x " + std::to_string(info.bytes_per_sample) + " byte(s), " + std::to_string(decoded) +
                    " bytes decoded; read_image decodes at most " + std::to_string(kMaxImageDecodeBytes));
  return info;
}

HostImage read_image(const std::string& path) {
  check_image_file(path);
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  } catch (const cv::Exception& e) {
    throw Error(ErrorCategory::io, "cannot read image '" + path + "': " + e.what());
  }
  if (m.empty())
    throw Error(ErrorCategory::io,
                "cannot read image '" + path + "': not a readable PNG, TIFF, PGM/PPM or JPEG, or truncated");
  if (m.channels() == 3 || m.channels() == 4) {
    cv::Mat grey;
    // OpenCV's BGR->grey weights are BT.601's 0.299 R + 0.587 G + 0.114 B.
    cv::cvtColor(m, grey, m.channels() == 3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
    m = grey;
  } else if (m.channels() != 1) {
    throw Error(ErrorCategory::io,
                "image '" + path + "' has " + std::to_string(m.channels()) + " channels (1, 3 or 4)");
  }
  PixelType type;
  switch (m.depth()) {
    case CV_8U:
      type = PixelType::u8;
      break;
    case CV_16U:
      type = PixelType::u16;
      break;
    case CV_32F:
      type = PixelType::f32;
      break;
    case CV_64F:
      m.convertTo(m, CV_32F);
      type = PixelType::f32;
      break;
    default:
      throw Error(ErrorCategory::io, "image '" + path + "' has an unsupported sample type (8-bit, 16-bit or float)");
  }
  HostImage out(type, m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y)
    std::memcpy(out.row<unsigned char>(0) + static_cast<std::size_t>(y) * m.cols * pixel_size(type), m.ptr(y),
                static_cast<std::size_t>(m.cols) * pixel_size(type));
  return out;
}

void write_image(const std::string& path, ConstImageView image) {
  detail::check_view("image", image);
  cv::Mat m(image.height, image.width, cv_depth(image.type), const_cast<void*>(image.data),
            image.stride * pixel_size(image.type));
  const std::filesystem::path p(path);
  const std::filesystem::path tmp =
      p.parent_path() / ("." + p.stem().string() + ".tmp" + std::to_string(::getpid()) + p.extension().string());
  bool ok = false;
  try {
    ok = cv::imwrite(tmp.string(), m);
  } catch (const cv::Exception& e) {
    std::remove(tmp.c_str());
    throw Error(ErrorCategory::io, "cannot write image '" + path + "': " + e.what());
  }
  if (!ok) {
    std::remove(tmp.c_str());
    throw Error(ErrorCategory::io,
                "cannot write image '" + path + "' (" + to_string(image.type) + "; use .png for u8/u16, .tif for f32)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, p, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw Error(ErrorCategory::io, "cannot write image '" + path + "': " + ec.message());
  }
}

}  // namespace daa
