// backends/vulkan/bands.h - images larger than one descriptor's range. A buffer may be as
// large as one allocation (2 GiB on lavapipe), but a storage-buffer descriptor binds at most
// maxStorageBufferRange bytes (128 MiB there). So every kernel runs over bands of output
// rows: each dispatch binds only the rows its band reads (the band plus the kernel's halo)
// and the shader indexes a bound image as origin + y * stride + x, origin being minus the
// first bound element. When the whole image fits the range there is one band, bound whole.
#pragma once

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "vulkan_internal.h"

namespace daa::vulkan {

/// Where a binding may start: minStorageBufferOffsetAlignment (a power of two), at least 16
/// bytes, so that origins are whole uvec4 / vec4 (shaders that read rows as 16-byte vectors,
/// e.g. horn_schunck_jacobi.comp, index them as (origin + y * stride + x) / 4).
inline VkDeviceSize bind_alignment(const Device& dev) { return std::max<VkDeviceSize>(dev.offset_alignment(), 16); }

/// Rows [r0, r1) of `img` (clamped to the image) as one descriptor, and the origin the
/// shader adds to y * stride + x (elements of the image's type; <= 0).
struct RowsBinding {
  Binding binding;
  std::int32_t origin;
};

/// The same for a buffer holding `height` rows of `stride` elements of `ps` bytes.
inline RowsBinding bind_rows(const Device& dev, const Allocation* a, std::size_t ps, int stride, int height, int r0,
                             int r1) {
  r0 = std::clamp(r0, 0, height - 1);
  r1 = std::clamp(r1, r0 + 1, height);
  const VkDeviceSize row = ps * static_cast<VkDeviceSize>(stride);
  const VkDeviceSize align = bind_alignment(dev);
  // Offsets must be multiples of minStorageBufferOffsetAlignment: start up to align - 1 bytes
  // early (rows are multiples of 16 bytes, so u8/u16 words stay whole).
  const VkDeviceSize begin = static_cast<VkDeviceSize>(r0) * row / align * align;
  const VkDeviceSize end = static_cast<VkDeviceSize>(r1) * row;
  return {Binding(a, begin, end - begin), -static_cast<std::int32_t>(begin / ps)};
}

inline RowsBinding bind_rows(const Device& dev, const ImageBuffer& img, int r0, int r1) {
  return bind_rows(dev, img.mem.get(), pixel_size(img.type), img.stride, img.height, r0, r1);
}

/// Output row bands [y0, y1) covering [0, height): each band has a multiple of `step` rows
/// (except the last) and, with `above` rows before and `below` after it, fits one
/// descriptor of rows of `row_bytes` (the widest row among the kernel's images).
inline std::vector<std::pair<int, int>> plan_bands(const Device& dev, int height, std::size_t row_bytes, int above,
                                                   int below, int step, const char* kernel) {
  const VkDeviceSize range = dev.max_range(), align = bind_alignment(dev);
  if (static_cast<VkDeviceSize>(height) * row_bytes <= range) return {{0, height}};
  const VkDeviceSize slack = align > 1 ? align - 1 : 0;
  const long long rows = range > slack ? static_cast<long long>((range - slack) / row_bytes) : 0;
  const long long band = (rows - above - below) / step * step;
  if (band < step)
    throw Error(ErrorCategory::unsupported,
                std::string("vulkan: ") + kernel + " needs " + std::to_string(step + above + below) + " rows of " +
                    std::to_string(row_bytes) + " bytes in one descriptor, above the range " + std::to_string(range));
  std::vector<std::pair<int, int>> out;
  for (long long y = 0; y < height; y += band)
    out.emplace_back(static_cast<int>(y), static_cast<int>(std::min<long long>(height, y + band)));
  return out;
}

/// Bytes of one device row of `img`.
inline std::size_t row_bytes(const ImageBuffer& img) {
  return pixel_size(img.type) * static_cast<std::size_t>(img.stride);
}

}  // namespace daa::vulkan
