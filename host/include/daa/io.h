// daa/io.h - image and flow files.
#pragma once

#include "daa/export.h"

#include <string>

#include "daa/image.h"

namespace daa {

/// Reads PNG, TIFF, PGM/PPM or JPEG (8/16-bit, or 32-bit float TIFF). Colour is turned to
/// grey with BT.601 luma. Throws ErrorCategory::io naming the file on failure.
DAA_API HostImage read_image(const std::string& path);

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
