// tests/test_image_file.cpp - daa/io.h's image files: read_image_info agrees with what
// write_image wrote, read_image round-trips, and a header announcing more than read_image
// holds is refused from the header (fuzz_image_decode found a 286-byte TIFF announcing
// 12038 x 58884 floats, which OpenCV tried to allocate: 2.8 GB).
#include <gtest/gtest.h>

#if !DAA_KERNELS_ONLY
#include <array>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <vector>

#include "daa/error.h"
#include "daa/io.h"
#include "harness.h"

namespace daa {
namespace {

using Bytes = std::vector<unsigned char>;

std::string scratch(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("daa_image_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" + name))
      .string();
}

std::string write_file(const std::string& name, const Bytes& bytes) {
  const std::string path = scratch(name);
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  return path;
}

void put(Bytes& b, std::uint32_t v, int n, bool little) {
  for (int i = 0; i < n; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * (little ? i : n - 1 - i))));
}

// A TIFF of one directory, no pixel data: entries are (tag, type, value) with count 1.
Bytes tiff(bool little, const std::vector<std::array<std::uint32_t, 3>>& entries, std::uint32_t ifd = 8) {
  Bytes b = little ? Bytes{'I', 'I', 42, 0} : Bytes{'M', 'M', 0, 42};
  put(b, ifd, 4, little);
  put(b, static_cast<std::uint32_t>(entries.size()), 2, little);
  for (const auto& [tag, type, value] : entries) {
    put(b, tag, 2, little);
    put(b, type, 2, little);
    put(b, 1, 4, little);
    if (type == 3) {
      put(b, value, 2, little);
      put(b, 0, 2, little);
    } else {
      put(b, value, 4, little);
    }
  }
  put(b, 0, 4, little);
  return b;
}

Bytes png_ihdr(std::uint32_t width, std::uint32_t height, int depth, int colour_type) {
  Bytes b{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R'};
  put(b, width, 4, false);
  put(b, height, 4, false);
  b.insert(b.end(), {static_cast<unsigned char>(depth), static_cast<unsigned char>(colour_type), 0, 0, 0, 0, 0, 0, 0});
  return b;
}

Bytes text(const std::string& s) { return Bytes(s.begin(), s.end()); }

// read_image's error for `bytes`, "" when it does not throw.
std::string read_error(const std::string& name, const Bytes& bytes) {
  const std::string path = write_file(name, bytes);
  std::string message;
  try {
    read_image(path);
  } catch (const Error& e) {
    EXPECT_EQ(e.category(), ErrorCategory::io) << e.what();
    message = e.what();
  }
  std::filesystem::remove(path);
  return message;
}

TEST(ImageFile, HeaderMatchesWhatWasWritten) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  struct Case {
    PixelType type;
    const char* extension;
    const char* format;
  };
  for (const Case c :
       {Case{PixelType::u8, ".png", "png"}, Case{PixelType::u16, ".png", "png"}, Case{PixelType::u8, ".pgm", "pnm"},
        Case{PixelType::u16, ".pgm", "pnm"}, Case{PixelType::u8, ".tif", "tiff"}, Case{PixelType::u16, ".tif", "tiff"},
        Case{PixelType::f32, ".tif", "tiff"}}) {
    const int w = std::uniform_int_distribution<int>(1, 301)(rng), h = std::uniform_int_distribution<int>(1, 211)(rng);
    SCOPED_TRACE("seed=" + std::to_string(seed) + " " + to_string(c.type) + " " + std::to_string(w) + "x" +
                 std::to_string(h) + " " + c.extension);
    const HostImage image = test::random_image(c.type, w, h, rng);
    const std::string path = scratch(std::string("rt") + c.extension);
    write_image(path, image.view());
    const ImageInfo info = read_image_info(path);
    EXPECT_EQ(info.format, c.format);
    EXPECT_EQ(info.width, w);
    EXPECT_EQ(info.height, h);
    EXPECT_EQ(info.channels, 1);
    EXPECT_EQ(info.bytes_per_sample, static_cast<int>(pixel_size(c.type)));
    EXPECT_EQ(test::bit_difference(read_image(path), image), "");
    std::filesystem::remove(path);
  }
  // Colour files: the channels before the grey conversion.
  const cv::Mat colour(37, 53, CV_8UC3, cv::Scalar(10, 200, 30));
  for (const char* extension : {".png", ".ppm", ".tif", ".jpg"}) {
    SCOPED_TRACE(extension);
    const std::string path = scratch(std::string("colour") + extension);
    ASSERT_TRUE(cv::imwrite(path, colour));
    const ImageInfo info = read_image_info(path);
    EXPECT_EQ(info.width, 53);
    EXPECT_EQ(info.height, 37);
    EXPECT_EQ(info.channels, 3);
    EXPECT_EQ(info.bytes_per_sample, 1);
    const HostImage grey = read_image(path);
    EXPECT_EQ(grey.width(), 53);
    EXPECT_EQ(grey.height(), 37);
    std::filesystem::remove(path);
  }
}

TEST(ImageFile, PnmCommentEndsAtCarriageReturn) {
  // OpenCV's PNM reader ends a comment at '\r' as well as '\n' (fuzz_image_decode: the header
  // said 1x66 where OpenCV read 1x1).
  Bytes pgm = text("P5 3 #comment\r2 255\n");
  pgm.insert(pgm.end(), {1, 2, 3, 4, 5, 6});
  const std::string path = write_file("cr.pgm", pgm);
  const ImageInfo info = read_image_info(path);
  EXPECT_EQ(info.width, 3);
  EXPECT_EQ(info.height, 2);
  const HostImage image = read_image(path);
  EXPECT_EQ(image.width(), 3);
  EXPECT_EQ(image.height(), 2);
  EXPECT_EQ(image.at<std::uint8_t>(2, 1), 6);
  std::filesystem::remove(path);
}

TEST(ImageFile, RealFrameHeader) {
  const ImageInfo info = read_image_info(DAA_DATA_DIR "/middlebury_rubberwhale/frame10.png");
  EXPECT_EQ(info.format, "png");
  EXPECT_EQ(info.width, 584);
  EXPECT_EQ(info.height, 388);
}

TEST(ImageFile, OversizedHeadersAreRefusedBeforeDecoding) {
  // fuzz_image_decode's find: 12038 x 58884 float pixels (7e8 pixels, 2.8 GB).
  std::string e = read_error("huge.tif", tiff(true, {{256, 3, 12038}, {257, 3, 58884}, {258, 3, 32}, {277, 3, 1}}));
  EXPECT_NE(e.find("announces 12038x58884 pixels"), std::string::npos) << e;
  EXPECT_NE(e.find("at most 268435456 pixels"), std::string::npos) << e;
  // Big-endian LONGs; 2^28 pixels is within the pixel limit, but RGB floats are 3 GiB.
  e = read_error("rgbf.tif", tiff(false, {{256, 4, 16384}, {257, 4, 16384}, {258, 3, 32}, {262, 3, 2}, {277, 3, 3}}));
  EXPECT_NE(e.find("16384x16384 pixels of 3 channel(s) x 4 byte(s), 3221225472 bytes decoded"), std::string::npos) << e;
  EXPECT_NE(e.find("at most 1073741824"), std::string::npos) << e;

  e = read_error("wide.png", png_ihdr(70000, 10, 8, 0));
  EXPECT_NE(e.find("announces 70000x10 pixels; read_image takes 1 to 65536 per side"), std::string::npos) << e;
  e = read_error("zero.png", png_ihdr(0, 10, 8, 0));
  EXPECT_NE(e.find("announces 0x10 pixels"), std::string::npos) << e;
  e = read_error("deep.png", png_ihdr(16384, 16384, 16, 6));
  EXPECT_NE(e.find("of 4 channel(s) x 2 byte(s), 2147483648 bytes decoded"), std::string::npos) << e;

  e = read_error("big.pgm", text("P5\n# a comment 1 1\n20000 20000\n255\n"));
  EXPECT_NE(e.find("announces 20000x20000 pixels"), std::string::npos) << e;
  e = read_error("deep.ppm", text("P6 16384 16384 65535\n"));
  EXPECT_NE(e.find("of 3 channel(s) x 2 byte(s)"), std::string::npos) << e;

  Bytes jpeg{0xFF, 0xD8, 0xFF, 0xE0, 0, 16, 'J', 'F', 'I', 'F', 0, 1, 1, 0, 0, 1, 0, 1, 0, 0};
  jpeg.insert(jpeg.end(), {0xFF, 0xC2, 0, 17, 8, 0xFF, 0xFF, 0xFF, 0xFE, 3, 1, 0x11, 0, 2, 0x11, 0, 3, 0x11, 0});
  e = read_error("big.jpg", jpeg);
  EXPECT_NE(e.find("announces 65534x65535 pixels"), std::string::npos) << e;
}

TEST(ImageFile, MalformedHeadersNameTheProblem) {
  std::string e = read_error("far.tif", tiff(true, {{256, 3, 10}, {257, 3, 10}}, 1000000));
  EXPECT_NE(e.find("its TIFF header is malformed"), std::string::npos) << e;
  EXPECT_NE(e.find("past the end"), std::string::npos) << e;
  e = read_error("nosize.tif", tiff(true, {{258, 3, 8}}));
  EXPECT_NE(e.find("no ImageWidth or ImageLength"), std::string::npos) << e;
  e = read_error("sos.jpg", Bytes{0xFF, 0xD8, 0xFF, 0xDA, 0, 2, 0, 0});
  EXPECT_NE(e.find("its JPEG header is malformed (its image data starts before its frame header)"), std::string::npos)
      << e;
  e = read_error("short.png", Bytes{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0});
  EXPECT_NE(e.find("its PNG header is malformed"), std::string::npos) << e;
  e = read_error("nowidth.pgm", text("P5\n# only a comment\n"));
  EXPECT_NE(e.find("its PGM/PPM header is malformed (it ends before the width)"), std::string::npos) << e;
}

}  // namespace
}  // namespace daa
#endif
