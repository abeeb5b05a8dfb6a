// backends/halide/halide_runtime.h - host-side glue shared by the Halide launchers: buffers in
// host memory, halide_buffer_t views of them, and the error handler that turns a pipeline's
// failure into daa::Error.
#pragma once

#include <HalideBuffer.h>
#include <HalideRuntime.h>

#include <cstdlib>
#include <memory>
#include <string>

#include "../backend.h"

namespace daa::halide {

/// A host-memory image, 64-byte aligned (a full AVX-512 vector) and tightly packed.
struct HostBuffer final : detail::Buffer {
  HostBuffer(detail::MemoryCounter& counter, PixelType t, int w, int h);
  ~HostBuffer() override;
  HostBuffer(const HostBuffer&) = delete;
  HostBuffer& operator=(const HostBuffer&) = delete;

  detail::MemoryCounter& counter;
  std::size_t size = 0;
  void* data = nullptr;

  /// A halide_buffer_t over this memory (x = dim 0, y = dim 1), valid while *this lives.
  Halide::Runtime::Buffer<void, 2> hb() const;
  ConstImageView view() const { return ConstImageView(data, type, width, height, width); }
  ImageView view() { return ImageView(data, type, width, height, width); }
};

const HostBuffer& host(const detail::Buffer& b);
HostBuffer& host(detail::Buffer& b);

/// The user_context every pipeline call passes (the libraries are built with the
/// user_context feature): the error handler appends Halide's message here, whichever worker
/// thread reports it, so concurrent contexts never mix their errors.
struct Call {
  std::string message;
};

/// Installs the error handler (once per process).
void install_error_handler();
/// Throws daa::Error with Halide's message when a pipeline returned rc != 0.
void check(int rc, const Call& call, const char* pipeline);

}  // namespace daa::halide
