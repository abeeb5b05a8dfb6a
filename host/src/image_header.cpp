// host/src/image_header.cpp - an image file's size from its header, before any decoder
// allocates for it: read_image refuses what it could not hold (a 4 KB TIFF can announce
// 12038 x 58884 float pixels, 2.8 GB) with an error instead of a failed allocation.
#include <algorithm>
#include <cstdint>
#include <fstream>

#include "daa/error.h"
#include "daa/io.h"

namespace daa {

namespace {

// Reads bytes at offsets of one file; a read past the end is a malformed header.
class HeaderReader {
 public:
  HeaderReader(const std::string& path, const char* format)
      : path_(path), format_(format), in_(path, std::ios::binary) {
    if (!in_) throw Error(ErrorCategory::io, "cannot read image '" + path + "': cannot open it");
    in_.seekg(0, std::ios::end);
    size_ = static_cast<std::uint64_t>(in_.tellg());
  }
  [[noreturn]] void malformed(const std::string& what) const {
    throw Error(ErrorCategory::io,
                "cannot read image '" + path_ + "': its " + format_ + " header is malformed (" + what + ")");
  }
  std::uint64_t size() const { return size_; }
  void read(std::uint64_t offset, void* out, std::size_t n) {
    if (offset > size_ || n > size_ - offset)
      malformed(std::to_string(n) + " bytes at offset " + std::to_string(offset) + " are past the end of its " +
                std::to_string(size_) + " bytes");
    in_.seekg(static_cast<std::streamoff>(offset));
    in_.read(static_cast<char*>(out), static_cast<std::streamsize>(n));
    if (!in_) malformed("cannot read offset " + std::to_string(offset));
  }
  std::uint8_t u8(std::uint64_t offset) {
    std::uint8_t b = 0;
    read(offset, &b, 1);
    return b;
  }
  // Big-endian unless little is set (TIFF's "II").
  std::uint32_t uint(std::uint64_t offset, int bytes, bool little = false) {
    std::uint8_t b[4] = {};
    read(offset, b, static_cast<std::size_t>(bytes));
    std::uint32_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= static_cast<std::uint32_t>(b[little ? i : bytes - 1 - i]) << (8 * i);
    return v;
  }

 private:
  std::string path_;
  const char* format_;
  std::ifstream in_;
  std::uint64_t size_ = 0;
};

int bytes_per_sample(unsigned bits) { return bits <= 8 ? 1 : bits <= 16 ? 2 : bits <= 32 ? 4 : 8; }

ImageInfo png_info(HeaderReader& r) {
  // The first chunk is IHDR: width, height (4 bytes each), bit depth, colour type.
  char tag[4];
  r.read(12, tag, 4);
  if (std::string(tag, 4) != "IHDR") r.malformed("the first chunk is not IHDR");
  ImageInfo info;
  info.width = r.uint(16, 4);
  info.height = r.uint(20, 4);
  const unsigned depth = r.u8(24), colour_type = r.u8(25);
  info.bytes_per_sample = bytes_per_sample(depth);
  // Grey, -, RGB, palette (decoded to RGB, RGBA when it holds alpha), grey+alpha, -, RGBA.
  static constexpr int kChannels[7] = {1, 0, 3, 4, 2, 0, 4};
  if (colour_type > 6 || kChannels[colour_type] == 0) r.malformed("colour type " + std::to_string(colour_type));
  info.channels = kChannels[colour_type];
  return info;
}

// PNM: "P<n>", then whitespace-separated width, height and (but for bitmaps) maxval; '#'
// starts a comment to the end of the line, '\n' or '\r' (OpenCV's reader ends it at either:
// fuzz_image_decode found "P1 1#\r1\n..." read as 1x1).
ImageInfo pnm_info(HeaderReader& r) {
  const char kind = static_cast<char>(r.u8(1));
  std::uint64_t at = 2;
  auto number = [&](const char* what) -> std::uint64_t {
    for (;;) {
      if (at >= r.size()) r.malformed("it ends before the " + std::string(what));
      const char c = static_cast<char>(r.u8(at));
      if (c == '#') {
        ++at;
        while (at < r.size() && r.u8(at) != '\n' && r.u8(at) != '\r') ++at;
      } else if (c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f') {
        ++at;
      } else {
        break;
      }
    }
    std::uint64_t v = 0;
    int digits = 0;
    for (; at < r.size(); ++at, ++digits) {
      const char c = static_cast<char>(r.u8(at));
      if (c < '0' || c > '9') break;
      v = std::min<std::uint64_t>(v * 10 + static_cast<unsigned>(c - '0'), std::uint64_t{1} << 40);
    }
    if (digits == 0) r.malformed("the " + std::string(what) + " is not a number");
    ++at;  // OpenCV's reader takes the character after a number with it, whatever it is
    return v;
  };
  ImageInfo info;
  info.width = static_cast<long long>(number("width"));
  info.height = static_cast<long long>(number("height"));
  const bool bitmap = kind == '1' || kind == '4';
  const std::uint64_t maxval = bitmap ? 1 : number("maximum value");
  info.bytes_per_sample = maxval > 255 ? 2 : 1;
  info.channels = kind == '3' || kind == '6' ? 3 : 1;
  return info;
}

// TIFF: byte order, 42, the first directory's offset; its 12-byte entries hold the tags. Only
// the first image counts (read_image reads that one).
ImageInfo tiff_info(HeaderReader& r) {
  const bool little = r.u8(0) == 'I';
  const std::uint32_t ifd = r.uint(4, 4, little);
  const std::uint32_t entries = r.uint(ifd, 2, little);
  if (entries == 0) r.malformed("its first directory has no entries");
  long long width = -1, height = -1;
  unsigned samples = 1, bits = 1, photometric = 1;
  for (std::uint32_t e = 0; e < entries; ++e) {
    const std::uint64_t at = std::uint64_t{ifd} + 2 + 12ull * e;
    const std::uint32_t tag = r.uint(at, 2, little), type = r.uint(at + 2, 2, little),
                        count = r.uint(at + 4, 4, little);
    // A BYTE (type 1), SHORT (3) or LONG (4) value sits in the entry's last four bytes, at their start.
    auto value = [&]() -> std::uint32_t {
      if (type == 1) return r.u8(at + 8);
      if (type == 3) return r.uint(at + 8, 2, little);
      if (type == 4) return r.uint(at + 8, 4, little);
      r.malformed("tag " + std::to_string(tag) + " has type " + std::to_string(type) + ", not BYTE, SHORT or LONG");
    };
    // Readers differ on which of two size tags wins: refuse the file instead of guessing.
    if ((tag == 256 && width >= 0) || (tag == 257 && height >= 0))
      r.malformed((tag == 256 ? "ImageWidth" : "ImageLength") + std::string(" is given twice"));
    if (tag == 256) width = value();
    if (tag == 257) height = value();
    if (tag == 262) photometric = value();
    if (tag == 277) samples = std::min<std::uint32_t>(value(), 1u << 16);
    if (tag == 258 && count > 0) {
      // One SHORT per sample: in the entry when at most two, else at the offset it holds.
      if (type != 3) r.malformed("BitsPerSample has type " + std::to_string(type) + ", not SHORT");
      bits = count <= 2 ? r.uint(at + 8, 2, little) : r.uint(r.uint(at + 8, 4, little), 2, little);
    }
  }
  if (width < 0 || height < 0) r.malformed("no ImageWidth or ImageLength tag");
  ImageInfo info;
  info.width = width;
  info.height = height;
  info.bytes_per_sample = bytes_per_sample(bits);
  // Photometric 0, 1 (grey) and 4 (mask) keep their samples; the colour models (RGB, palette,
  // CMYK, YCbCr, Lab) decode to three or four channels.
  const bool grey = photometric <= 1 || photometric == 4;
  info.channels = static_cast<int>(grey ? std::max(samples, 1u) : std::max(samples, 3u));
  return info;
}

// JPEG: segments from SOI on, each 0xFF <marker> <length>, until the frame header (SOF0-15
// but DHT C4, JPG C8 and DAC CC): precision, height, width, components.
ImageInfo jpeg_info(HeaderReader& r) {
  std::uint64_t at = 2;
  for (;;) {
    while (r.u8(at) != 0xFF) ++at;  // libjpeg skips stray bytes between segments too
    while (r.u8(at) == 0xFF) ++at;
    const unsigned marker = r.u8(at++);
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD8)) continue;  // no length
    if (marker == 0xD9 || marker == 0xDA) r.malformed("its image data starts before its frame header");
    const std::uint32_t length = r.uint(at, 2);
    if (length < 2) r.malformed("segment length " + std::to_string(length));
    if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
      ImageInfo info;
      info.bytes_per_sample = bytes_per_sample(r.u8(at + 2));
      info.height = r.uint(at + 3, 2);
      info.width = r.uint(at + 5, 2);
      info.channels = r.u8(at + 7);  // at most 255
      if (info.height == 0) r.malformed("height 0: a height given after the image data (DNL) is not supported");
      return info;
    }
    at += length;
  }
}

}  // namespace

ImageInfo read_image_info(const std::string& path) {
  const std::string format = image_format(path);
  if (format.empty())
    throw Error(ErrorCategory::io,
                "cannot read image '" + path + "': not a PNG, TIFF, PGM/PPM or JPEG file (by its first bytes)");
  HeaderReader r(path, format == "pnm" ? "PGM/PPM" : format == "tiff" ? "TIFF" : format == "png" ? "PNG" : "JPEG");
  ImageInfo info = format == "png"    ? png_info(r)
                   : format == "pnm"  ? pnm_info(r)
                   : format == "tiff" ? tiff_info(r)
                                      : jpeg_info(r);
  info.format = format;
  return info;
}

}  // namespace daa
