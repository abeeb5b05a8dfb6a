// backends/halide/halide_runtime.h - host-side glue shared by the Halide launchers: images
// in host memory (plus a device allocation on a GPU target), the halide_buffer_t each
// pipeline call receives, and the error handler that turns a failure into daa::Error.
#pragma once

#include <HalideBuffer.h>
#include <HalideRuntime.h>

#include <cstdlib>
#include <memory>
#include <string>

#include "../backend.h"

namespace daa::halide {

/// The user_context every pipeline and device call passes (the libraries are built with the
/// user_context feature): the error handler appends Halide's message here, whichever worker
/// thread reports it, so concurrent contexts never mix their errors.
struct Call {
  std::string message;
};

/// Installs the error handler (once per process).
void install_error_handler();
/// Throws daa::Error with Halide's message when a pipeline or device call returned rc != 0.
void check(int rc, const Call& call, const std::string& what);

/// Vulkan only (Halide 21.0.0): a device allocation whose size is a multiple of 64 bytes,
/// for a buffer of any size. The runtime's allocator cuts a region below the requested size
/// when it re-uses a free region 1-63 bytes larger than the request (README.md,
/// "halide-vulkan"); with every allocation a multiple of 64 bytes (these, and the generators'
/// intermediates: kernels/halide_gpu_schedule.h) no free region is ever that close. The
/// allocation is made for a 1-D `parent` over the same host memory (which must hold
/// padded(bytes) bytes) and lent to the buffer (`alias`: the same device handle); every copy
/// between host and device goes through the parent, so the runtime never sees the alias's
/// smaller size against the allocation (it would re-allocate it at that size). Pipelines see
/// the alias with its host copy never dirty (to_device first) and leave it device-dirty.
class WholeAllocation {
 public:
  /// True where this is needed: the Vulkan device interface.
  static bool needed(const halide_device_interface_t* device);
  static std::size_t padded(std::size_t bytes) { return (bytes + 63) / 64 * 64; }

  WholeAllocation() = default;
  WholeAllocation(const WholeAllocation&) = delete;
  WholeAllocation& operator=(const WholeAllocation&) = delete;
  ~WholeAllocation() { release(); }

  /// Allocates device memory for `alias` (dense; host memory of padded(bytes) bytes) and
  /// lends it; returns the runtime's error code.
  int attach(halide_buffer_t* alias, const halide_device_interface_t* device, Call& call);
  bool attached() const { return alias_ != nullptr; }
  /// If the alias's host copy is newer: copies it (padded) to the device.
  int to_device(Call& call);
  /// If the alias's device copy is newer: copies it (padded) to the host.
  int to_host(Call& call);
  /// Takes the handle back from the alias and frees the allocation.
  void release();
  /// Exchanges the allocations (not the aliases) with `o` (HlBuffer::swap_storage).
  void swap(WholeAllocation& o);

 private:
  halide_buffer_t* alias_ = nullptr;
  halide_dimension_t dim_{};
  halide_buffer_t parent_{};
};

/// An image of a Halide backend: 64-byte aligned (a full AVX-512 vector), tightly packed host
/// memory, and on a GPU target (device != nullptr) a device allocation of the same size made
/// up front through that target's device interface. One halide_buffer_t describes both for
/// the buffer's lifetime, so its host/device dirty bits say where the current pixels are:
/// a pipeline copies a host-dirty input to the device itself, and leaves its outputs
/// device-dirty; host code calls to_host() before it reads and host_written() after it writes.
struct HlBuffer final : detail::Buffer {
  HlBuffer(detail::MemoryCounter& counter, PixelType t, int w, int h,
           const halide_device_interface_t* device = nullptr);
  ~HlBuffer() override;
  HlBuffer(const HlBuffer&) = delete;
  HlBuffer& operator=(const HlBuffer&) = delete;

  detail::MemoryCounter& counter;
  std::size_t size = 0;  ///< bytes counted in `counter` (the device allocation's, or the host's)
  void* data = nullptr;  ///< host memory
  const halide_device_interface_t* device = nullptr;

  /// The buffer as a pipeline input (on Vulkan its host copy goes to the device here).
  halide_buffer_t* in() const;
  /// The buffer as a pipeline output that the call overwrites whole: stale host writes (a
  /// poison pattern, an earlier upload) must not count as newer than the result.
  halide_buffer_t* out() {
    buf_.set_host_dirty(false);
    return buf_.raw_buffer();
  }
  /// Makes the host memory current (a copy from the device only when the device is newer).
  void to_host() const;
  /// After host code wrote `data`: the device copy is stale.
  void host_written();
  /// Exchanges the pixels (host memory and device allocation) with `o`, of the same shape.
  void swap_storage(HlBuffer& o);

  ConstImageView view() const { return ConstImageView(data, type, width, height, width); }
  ImageView view() { return ImageView(data, type, width, height, width); }

 private:
  mutable Halide::Runtime::Buffer<void, 2> buf_;
  mutable WholeAllocation whole_;  // Vulkan: the device allocation buf_ uses
};

const HlBuffer& hl(const detail::Buffer& b);
HlBuffer& hl(detail::Buffer& b);

}  // namespace daa::halide
