// backends/opencl/buffers.cpp - device images: one cl_mem, or row bands when the image is
// larger than the device's largest allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE, or the
// max_alloc_bytes option). Kernels never see bands: the host runs them on windows it gathers
// with copy_rows (host/src/bands.cpp).
#include <algorithm>
#include <cstring>

#include "backends/opencl/launchers.h"

namespace daa::opencl {
namespace {

std::size_t row_bytes(PixelType type, int width) { return pixel_size(type) * static_cast<std::size_t>(width); }

// The buffer and row holding row y of b, and how many rows follow it there.
struct Where {
  cl_mem mem;
  int row;
  int rows;
};
Where locate(const ClBuffer& b, int y) {
  if (!b.banded()) return {b.mem.get(), y, b.height - y};
  const int k = y / b.band_rows, r = y % b.band_rows;
  return {b.bands[static_cast<std::size_t>(k)].get(), r, std::min(b.band_rows, b.height - k * b.band_rows) - r};
}

// Rows of a host view <-> an image, band by band.
template <class F>
void for_each_band(const ClBuffer& b, F f) {
  if (!b.banded()) {
    f(b.mem.get(), 0, b.height);
    return;
  }
  for (std::size_t k = 0; k < b.bands.size(); ++k) {
    const int y0 = static_cast<int>(k) * b.band_rows;
    f(b.bands[k].get(), y0, std::min(b.height, y0 + b.band_rows));
  }
}

}  // namespace

std::string frame_options(PixelType t) {
  switch (t) {
    case PixelType::u8:
      return "-DPIXEL=uchar -DPIXEL_MAX=255.0f";
    case PixelType::u16:
      return "-DPIXEL=ushort -DPIXEL_MAX=65535.0f";
    case PixelType::f32:
      return "-DPIXEL=float -DPIXEL_IS_FLOAT=1";
  }
  return "";
}

std::unique_ptr<ClBuffer> allocate_image(Runtime& rt, PixelType type, int width, int height,
                                         detail::MemoryCounter& memory) {
  auto b = std::make_unique<ClBuffer>();
  b->type = type;
  b->width = width;
  b->height = height;
  const std::size_t bytes = b->bytes(), row = row_bytes(type, width);
  if (bytes <= rt.max_alloc()) {
    b->mem = rt.image_memory(bytes, memory, "an image");
    return b;
  }
  if (row > rt.max_alloc())
    throw Error(ErrorCategory::out_of_memory,
                "opencl: one row of a " + std::string(to_string(type)) + " " + std::to_string(width) + "x" +
                    std::to_string(height) + " image (" + std::to_string(row) +
                    " bytes) exceeds the device's largest allocation of " + std::to_string(rt.max_alloc()) +
                    " bytes on '" + rt.device().name + "'");
  b->band_rows = static_cast<int>(std::min<std::size_t>(rt.max_alloc() / row, static_cast<std::size_t>(height)));
  for (int y0 = 0; y0 < height; y0 += b->band_rows) {
    const int rows = std::min(b->band_rows, height - y0);
    b->bands.push_back(rt.image_memory(row * static_cast<std::size_t>(rows), memory, "an image band"));
  }
  return b;
}

void upload_image(Runtime& rt, ConstImageView src, ClBuffer& dst, cl_command_queue queue) {
  if (!queue) queue = rt.queue();
  const std::size_t ps = pixel_size(src.type), row = row_bytes(src.type, src.width);
  for_each_band(dst, [&](cl_mem mem, int y0, int y1) {
    const auto* s = static_cast<const unsigned char*>(src.data) + ps * src.stride * static_cast<std::size_t>(y0);
    if (src.stride == static_cast<std::size_t>(src.width)) {
      check(rt.transfer(
                [&] { return clEnqueueWriteBuffer(queue, mem, CL_TRUE, 0, row * (y1 - y0), s, 0, nullptr, nullptr); }),
            "clEnqueueWriteBuffer");
    } else {
      const std::size_t origin[3] = {0, 0, 0}, region[3] = {row, static_cast<std::size_t>(y1 - y0), 1};
      check(rt.transfer([&] {
        return clEnqueueWriteBufferRect(queue, mem, CL_TRUE, origin, origin, region, row, 0, ps * src.stride, 0, s, 0,
                                        nullptr, nullptr);
      }),
            "clEnqueueWriteBufferRect");
    }
  });
}

void download_image(Runtime& rt, const ClBuffer& src, ImageView dst) {
  const std::size_t ps = pixel_size(dst.type), row = row_bytes(dst.type, dst.width);
  for_each_band(src, [&](cl_mem mem, int y0, int y1) {
    auto* d = static_cast<unsigned char*>(dst.data) + ps * dst.stride * static_cast<std::size_t>(y0);
    if (dst.stride == static_cast<std::size_t>(dst.width)) {
      check(rt.transfer([&] {
        return clEnqueueReadBuffer(rt.queue(), mem, CL_TRUE, 0, row * (y1 - y0), d, 0, nullptr, nullptr);
      }),
            "clEnqueueReadBuffer");
    } else {
      const std::size_t origin[3] = {0, 0, 0}, region[3] = {row, static_cast<std::size_t>(y1 - y0), 1};
      check(rt.transfer([&] {
        return clEnqueueReadBufferRect(rt.queue(), mem, CL_TRUE, origin, origin, region, row, 0, ps * dst.stride, 0, d,
                                       0, nullptr, nullptr);
      }),
            "clEnqueueReadBufferRect");
    }
  });
}

void copy_rows(Runtime& rt, const ClBuffer& src, int y0, int y1, ClBuffer& dst, int dst_y) {
  const std::size_t row = row_bytes(src.type, src.width);
  for (int y = y0; y < y1;) {
    const Where s = locate(src, y), d = locate(dst, dst_y + (y - y0));
    const int n = std::min({s.rows, d.rows, y1 - y});
    check(rt.transfer([&] {
      return clEnqueueCopyBuffer(rt.queue(), s.mem, d.mem, row * s.row, row * d.row, row * n, 0, nullptr, nullptr);
    }),
          "clEnqueueCopyBuffer(tiler rows)");
    y += n;
  }
}

}  // namespace daa::opencl
