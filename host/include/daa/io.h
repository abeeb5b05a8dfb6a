// daa/io.h - image and flow files.
#pragma once

#include "daa/export.h"

#include <string>

#include "daa/image.h"

namespace daa {

/// Reads PNG, TIFF, PGM/PPM or JPEG (8/16-bit, or 32-bit float TIFF). Colour is turned to
/// grey with BT.601 luma. Throws ErrorCategory::io naming the file on failure. Before any
/// decoder runs, the header's size must fit (check_image_file): at most 65536 per side and
/// 2^28 pixels (every frame the kernels take), and at most kMaxImageDecodeBytes decoded.
DAA_API HostImage read_image(const std::string& path);

/// The most bytes read_image lets a decoder produce for one file (width x height x channels
/// x bytes per sample, before the grey conversion): 1 GiB, a grey float frame of 2^28 pixels.
inline constexpr long long kMaxImageDecodeBytes = 1LL << 30;

/// What an image file's header says, read without decoding its pixels.
struct ImageInfo {
  std::string format;  ///< as image_format()
  long long width = 0, height = 0;
  /// The channels the decoder yields at most: 1 grey, 2 grey + alpha, 3 colour, 4 colour +
  /// alpha (a palette PNG counts 4: its palette may hold alpha).
  int channels = 0;
  int bytes_per_sample = 0;  ///< 1, 2, 4 or 8 (float TIFF: 4)
};

/// The header of a file read_image would decode: its format is one read_image takes and its
/// size is within read_image's limits; else throws ErrorCategory::io naming the file.
DAA_API ImageInfo check_image_file(const std::string& path);

/// Reads the header of a file image_format() names. Throws ErrorCategory::io naming the file
/// when it is not one or its header is malformed. The size is the header's, unchecked.
DAA_API ImageInfo read_image_info(const std::string& path);

/// The format the file's first bytes name: "png", "tiff", "pnm" (PGM/PPM/PBM) or "jpeg"; ""
/// for anything else, unreadable files included. read_image refuses what this does not name
/// before any decoder sees it (OpenCV's other decoders, DICOM's among them, abort the process
/// on some malformed files).
DAA_API std::string image_format(const std::string& path);

/// Writes u8/u16 as PNG (or whatever the extension says), f32 as TIFF. The file appears
/// complete or not at all (written to a temporary name, then renamed).
DAA_API void write_image(const std::string& path, ConstImageView image);

/// A dense flow field (two f32 images of one size).
struct FlowField {
  HostImage u;
  HostImage v;
};

/// Middlebury .flo: magic 202021.25, int32 width, height, then interleaved float32 (u, v).
DAA_API FlowField read_flo(const std::string& path);
DAA_API void write_flo(const std::string& path, const FlowField& flow);

/// Colour-coded flow picture (Middlebury colour wheel), RGB 8-bit, 3 bytes per pixel,
/// normalised by the largest magnitude (or by max_magnitude when > 0). Written as PNG.
DAA_API void write_flow_png(const std::string& path, const FlowField& flow, double max_magnitude = 0.0);

}  // namespace daa
