// daa/image.h - pixel types and host-side image views.
#pragma once

#include "daa/export.h"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace daa {

/// Pixel types every kernel accepts (SPEC.md, Conventions).
enum class PixelType : std::uint8_t { u8, u16, f32 };

/// Bytes per pixel of a type.
DAA_API std::size_t pixel_size(PixelType type);
/// "u8", "u16" or "f32".
DAA_API const char* to_string(PixelType type);
/// Full-scale value used by f(I): 255, 65535, or 1 for f32.
DAA_API double pixel_scale(PixelType type);

/// A read-only view of caller memory: single channel, row-major, `stride` in elements.
struct ConstImageView {
  const void* data = nullptr;
  PixelType type = PixelType::u8;
  int width = 0;
  int height = 0;
  std::size_t stride = 0;  ///< elements between row starts, >= width

  ConstImageView() = default;
  ConstImageView(const void* d, PixelType t, int w, int h, std::size_t s = 0)
      : data(d), type(t), width(w), height(h), stride(s ? s : static_cast<std::size_t>(w)) {}

  /// Start of row y, typed.
  template <class T>
  const T* row(int y) const {
    return static_cast<const T*>(data) + static_cast<std::size_t>(y) * stride;
  }
};

/// A writable view of caller memory.
struct ImageView {
  void* data = nullptr;
  PixelType type = PixelType::u8;
  int width = 0;
  int height = 0;
  std::size_t stride = 0;

  ImageView() = default;
  ImageView(void* d, PixelType t, int w, int h, std::size_t s = 0)
      : data(d), type(t), width(w), height(h), stride(s ? s : static_cast<std::size_t>(w)) {}

  template <class T>
  T* row(int y) const {
    return static_cast<T*>(data) + static_cast<std::size_t>(y) * stride;
  }
  operator ConstImageView() const { return ConstImageView(data, type, width, height, stride); }
};

/// An owning, contiguous host image (stride == width). Used by the CLI, tests and the
/// synthetic scene generator; the kernels take views, not this.
class DAA_API HostImage {
 public:
  HostImage() = default;
  /// Zero-filled image; throws daa::Error on a bad size.
  HostImage(PixelType type, int width, int height);

  PixelType type() const { return type_; }
  int width() const { return width_; }
  int height() const { return height_; }
  bool empty() const { return width_ == 0 || height_ == 0; }
  void* data() { return bytes_.data(); }
  const void* data() const { return bytes_.data(); }
  std::size_t size_bytes() const { return bytes_.size(); }

  template <class T>
  T* row(int y) {
    return reinterpret_cast<T*>(bytes_.data()) + static_cast<std::size_t>(y) * width_;
  }
  template <class T>
  const T* row(int y) const {
    return reinterpret_cast<const T*>(bytes_.data()) + static_cast<std::size_t>(y) * width_;
  }
  template <class T>
  T& at(int x, int y) {
    return row<T>(y)[x];
  }
  template <class T>
  const T& at(int x, int y) const {
    return row<T>(y)[x];
  }

  ImageView view() { return ImageView(data(), type_, width_, height_, width_); }
  ConstImageView view() const { return ConstImageView(data(), type_, width_, height_, width_); }
  operator ConstImageView() const { return view(); }

 private:
  PixelType type_ = PixelType::u8;
  int width_ = 0;
  int height_ = 0;
  std::vector<unsigned char> bytes_;
};

/// Copies src into dst (same type and size, strides may differ).
DAA_API void copy_image(ConstImageView src, ImageView dst);

}  // namespace daa
