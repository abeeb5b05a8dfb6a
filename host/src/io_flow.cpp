// host/src/io_flow.cpp - Middlebury .flo files and the colour-coded flow picture.
//
// .flo (Middlebury flow-code README): float32 magic 202021.25, int32 width, int32 height,
// then width*height interleaved float32 (u, v) pairs in row-major order, little endian.
#include <unistd.h>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <vector>

#include "daa/error.h"
#include "daa/io.h"
#include "validate.h"

namespace daa {

namespace {

constexpr float kFloMagic = 202021.25f;
constexpr std::size_t kFloHeader = 12;

[[noreturn]] void io_fail(const std::string& message) { throw Error(ErrorCategory::io, message); }

// Explicit little-endian decoding so the format does not depend on the host's byte order.
std::uint32_t get_le32(const unsigned char* p) {
  return std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[3]) << 24;
}
void put_le32(unsigned char* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}
float get_f32(const unsigned char* p) {
  const std::uint32_t bits = get_le32(p);
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}
void put_f32(unsigned char* p, float f) {
  std::uint32_t bits;
  std::memcpy(&bits, &f, 4);
  put_le32(p, bits);
}

std::string num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

/// A temporary name next to `path` (same file system, so the rename is atomic).
std::filesystem::path temp_name(const std::string& path, const std::string& extension) {
  const std::filesystem::path p(path);
  return p.parent_path() / ("." + p.filename().string() + ".tmp" + std::to_string(::getpid()) + extension);
}

/// Moves a completely written temporary file onto `path`, or removes it and throws.
void commit(const std::filesystem::path& tmp, const std::string& path) {
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    io_fail("cannot write '" + path + "': " + ec.message());
  }
}

void check_flow(const FlowField& flow, const char* what) {
  const HostImage& u = flow.u;
  const HostImage& v = flow.v;
  if (u.empty() || v.empty()) detail::fail(std::string(what) + ": the flow field is empty");
  if (u.type() != PixelType::f32 || v.type() != PixelType::f32)
    detail::fail(std::string(what) + ": flow u, v must be f32, got " + to_string(u.type()) + ", " +
                 to_string(v.type()));
  if (u.width() != v.width() || u.height() != v.height())
    detail::fail(std::string(what) + ": flow u is " + std::to_string(u.width()) + "x" + std::to_string(u.height()) +
                 " but v is " + std::to_string(v.width()) + "x" + std::to_string(v.height()) + " (must match)");
}

// The Middlebury colour wheel: hue sectors red-yellow, yellow-green, green-cyan, cyan-blue,
// blue-magenta, magenta-red with 15, 6, 4, 11, 13, 6 steps (chosen by Baker et al. so that
// perceptually similar hue changes get similar angular extent).
std::vector<std::array<double, 3>> colour_wheel() {
  struct Sector {
    int steps;
    int rising;   // channel going 0 -> 255 (or -1)
    int falling;  // channel going 255 -> 0 (or -1)
    int full;     // channel held at 255
  };
  // Channels: 0 = R, 1 = G, 2 = B.
  const Sector sectors[] = {{15, 1, -1, 0}, {6, -1, 0, 1},  {4, 2, -1, 1},
                            {11, -1, 1, 2}, {13, 0, -1, 2}, {6, -1, 2, 0}};
  std::vector<std::array<double, 3>> wheel;
  for (const Sector& s : sectors)
    for (int i = 0; i < s.steps; ++i) {
      std::array<double, 3> c{0.0, 0.0, 0.0};
      c[s.full] = 255.0;
      if (s.rising >= 0) c[s.rising] = std::floor(255.0 * i / s.steps);
      if (s.falling >= 0) c[s.falling] = 255.0 - std::floor(255.0 * i / s.steps);
      wheel.push_back(c);
    }
  return wheel;
}

bool known(float u, float v) {
  return std::isfinite(u) && std::isfinite(v) && std::fabs(u) <= 1e9f && std::fabs(v) <= 1e9f;
}

}  // namespace

FlowField read_flo(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) io_fail("cannot read flow file '" + path + "': no such file");
  std::ifstream f(path, std::ios::binary);
  if (!f) io_fail("cannot read flow file '" + path + "': cannot open it");
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) io_fail("cannot read flow file '" + path + "': " + ec.message());
  unsigned char header[kFloHeader];
  if (size < kFloHeader || !f.read(reinterpret_cast<char*>(header), kFloHeader))
    io_fail("flow file '" + path + "' is truncated: " + std::to_string(size) + " bytes, a .flo header needs " +
            std::to_string(kFloHeader));
  const float magic = get_f32(header);
  if (magic != kFloMagic)
    io_fail("flow file '" + path + "' has a bad header: magic = " + num(magic) +
            ", a Middlebury .flo starts with 202021.25");
  const auto width = static_cast<std::int32_t>(get_le32(header + 4));
  const auto height = static_cast<std::int32_t>(get_le32(header + 8));
  if (width < 1 || width > detail::kMaxSide || height < 1 || height > detail::kMaxSide ||
      static_cast<long long>(width) * height > detail::kMaxPixels)
    io_fail("flow file '" + path + "' has a bad header: size " + std::to_string(width) + "x" + std::to_string(height) +
            " is outside [1, " + std::to_string(detail::kMaxSide) + "] per side and " +
            std::to_string(detail::kMaxPixels) + " pixels");
  const std::uintmax_t expected =
      kFloHeader + 8ull * static_cast<std::uint64_t>(width) * static_cast<std::uint64_t>(height);
  if (size < expected)
    io_fail("flow file '" + path + "' is truncated: " + std::to_string(size) + " bytes, " + std::to_string(width) +
            "x" + std::to_string(height) + " needs " + std::to_string(expected));
  if (size > expected)
    io_fail("flow file '" + path + "' has " + std::to_string(size - expected) + " bytes of trailing data after its " +
            std::to_string(width) + "x" + std::to_string(height) + " flow (expected " + std::to_string(expected) +
            " bytes)");
  FlowField flow{HostImage(PixelType::f32, width, height), HostImage(PixelType::f32, width, height)};
  std::vector<unsigned char> row(8 * static_cast<std::size_t>(width));
  for (int y = 0; y < height; ++y) {
    if (!f.read(reinterpret_cast<char*>(row.data()), static_cast<std::streamsize>(row.size())))
      io_fail("flow file '" + path + "' is truncated: reading row " + std::to_string(y) + " failed");
    float* u = flow.u.row<float>(y);
    float* v = flow.v.row<float>(y);
    for (int x = 0; x < width; ++x) {
      u[x] = get_f32(&row[8 * static_cast<std::size_t>(x)]);
      v[x] = get_f32(&row[8 * static_cast<std::size_t>(x) + 4]);
    }
  }
  return flow;
}

void write_flo(const std::string& path, const FlowField& flow) {
  check_flow(flow, "write_flo");
  const int width = flow.u.width(), height = flow.u.height();
  const std::filesystem::path tmp = temp_name(path, ".flo");
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) io_fail("cannot write flow file '" + path + "': cannot create a file in its folder");
    unsigned char header[kFloHeader];
    put_f32(header, kFloMagic);
    put_le32(header + 4, static_cast<std::uint32_t>(width));
    put_le32(header + 8, static_cast<std::uint32_t>(height));
    f.write(reinterpret_cast<const char*>(header), kFloHeader);
    std::vector<unsigned char> row(8 * static_cast<std::size_t>(width));
    for (int y = 0; y < height && f; ++y) {
      const float* u = flow.u.row<float>(y);
      const float* v = flow.v.row<float>(y);
      for (int x = 0; x < width; ++x) {
        put_f32(&row[8 * static_cast<std::size_t>(x)], u[x]);
        put_f32(&row[8 * static_cast<std::size_t>(x) + 4], v[x]);
      }
      f.write(reinterpret_cast<const char*>(row.data()), static_cast<std::streamsize>(row.size()));
    }
    f.close();
    if (!f) {
      std::remove(tmp.c_str());
      io_fail("writing flow file '" + path + "' failed (disk full or not writable?)");
    }
  }
  commit(tmp, path);
}

void write_flow_png(const std::string& path, const FlowField& flow, double max_magnitude) {
  check_flow(flow, "write_flow_png");
  if (!std::isfinite(max_magnitude) || max_magnitude < 0.0)
    detail::fail("max_magnitude = " + num(max_magnitude) + " must be finite and >= 0 (0: the largest magnitude)");
  const int width = flow.u.width(), height = flow.u.height();
  double scale = max_magnitude;
  if (scale == 0.0)
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const float u = flow.u.at<float>(x, y), v = flow.v.at<float>(x, y);
        if (known(u, v)) scale = std::max(scale, std::hypot(double(u), double(v)));
      }
  if (scale == 0.0) scale = 1.0;  // zero flow everywhere: every pixel is the wheel's white centre
  const auto wheel = colour_wheel();
  const int n = static_cast<int>(wheel.size());
  cv::Mat bgr(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      cv::Vec3b& out = bgr.at<cv::Vec3b>(y, x);
      const float fu = flow.u.at<float>(x, y), fv = flow.v.at<float>(x, y);
      if (!known(fu, fv)) {  // unknown flow is black, as in Middlebury's pictures
        out = cv::Vec3b(0, 0, 0);
        continue;
      }
      const double u = fu / scale, v = fv / scale;
      const double rad = std::hypot(u, v);
      // Angle to a fractional wheel index; flow pointing left (-x) is red, as in the paper.
      const double a = std::atan2(-v, -u) / std::numbers::pi;  // (-1, 1]
      const double fk = (a + 1.0) / 2.0 * (n - 1);
      const int k0 = std::clamp(static_cast<int>(std::floor(fk)), 0, n - 1);
      const int k1 = (k0 + 1) % n;
      const double f = fk - k0;
      for (int ch = 0; ch < 3; ++ch) {
        double col = ((1.0 - f) * wheel[k0][ch] + f * wheel[k1][ch]) / 255.0;
        // Saturation grows with magnitude up to the normalising radius; beyond it, darken.
        col = rad <= 1.0 ? 1.0 - rad * (1.0 - col) : col * 0.75;
        out[2 - ch] = static_cast<unsigned char>(std::lround(255.0 * std::clamp(col, 0.0, 1.0)));  // BGR order
      }
    }
  const std::filesystem::path tmp = temp_name(path, ".png");  // the extension makes OpenCV write PNG
  bool ok = false;
  try {
    ok = cv::imwrite(tmp.string(), bgr);
  } catch (const cv::Exception& e) {
    std::remove(tmp.c_str());
    io_fail("cannot write flow picture '" + path + "': " + e.what());
  }
  if (!ok) {
    std::remove(tmp.c_str());
    io_fail("cannot write flow picture '" + path + "'");
  }
  commit(tmp, path);
}

}  // namespace daa
