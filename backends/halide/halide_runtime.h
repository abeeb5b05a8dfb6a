// backends/halide/halide_runtime.h - host-side glue shared by the Halide launchers: images
// in host memory (plus a device allocation on a GPU target), the halide_buffer_t each
// pipeline call receives, and the error handler that turns a failure into daa::Error.
#pragma once

#include <HalideBuffer.h>
#include <HalideRuntime.h>

#include <atomic>
#include <cstdlib>
#include <memory>
#include <string>
#include <utility>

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
/// Throws daa::Error with Halide's message when a pipeline or device call returned rc != 0:
/// out_of_memory where the runtime could not allocate (halide_error_code_out_of_memory, or
/// halide_error_code_device_malloc_failed: its device allocation failed), else device.
void check(int rc, const Call& call, const std::string& what);

/// The test-only fault hook of a GPU backend (backends/faults.h): the plan its open spec asks
/// for, and whether it has lost its device. Every device allocation (halide_device_malloc),
/// host<->device copy (halide_copy_to_device, halide_copy_to_host) and pipeline call (a
/// launch, however many kernels it runs) the backend makes goes through hooked(); the device
/// allocations and copies a GPU pipeline makes inside itself (its intermediates) are the
/// generated code's and are not counted. The host CPU backend has none (null).
class FaultHook {
 public:
  explicit FaultHook(const detail::FaultPlan& plan) : plan_(plan) {}
  detail::FaultPlan& plan() { return plan_; }
  /// True once lose_device has struck: the backend is unusable (the host refuses every call).
  bool lost() const { return lost_.load(std::memory_order_relaxed); }

  /// `op()` (a runtime or pipeline call returning a Halide error code), unless the plan fails
  /// this operation: then `failure`, the code the runtime returns when that call fails, with
  /// the reason in `call` (as the error handler would have put the runtime's).
  template <class Op>
  int run(detail::FaultKind kind, int failure, Call& call, Op&& op) {
    const detail::FaultPlan::Outcome outcome = plan_.next(kind);
    if (outcome == detail::FaultPlan::Outcome::run) return std::forward<Op>(op)();
    return injected(kind, outcome, failure, call);
  }

 private:
  int injected(detail::FaultKind kind, detail::FaultPlan::Outcome outcome, int failure, Call& call);

  detail::FaultPlan plan_;
  std::atomic<bool> lost_{false};
};

/// `op()` through `hook` (FaultHook::run), or straight where there is none.
template <class Op>
int hooked(FaultHook* hook, detail::FaultKind kind, int failure, Call& call, Op&& op) {
  return hook ? hook->run(kind, failure, call, std::forward<Op>(op)) : std::forward<Op>(op)();
}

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
  /// lends it; returns the runtime's error code. The allocation and every later copy go
  /// through `hook` (null: none).
  int attach(halide_buffer_t* alias, const halide_device_interface_t* device, Call& call, FaultHook* hook);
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
  FaultHook* hook_ = nullptr;
  halide_dimension_t dim_{};
  halide_buffer_t parent_{};
};

/// An image of a Halide backend: 64-byte aligned (a full AVX-512 vector), tightly packed host
/// memory, and on a GPU target (device != nullptr) a device allocation of the same size made
/// up front through that target's device interface. One halide_buffer_t describes both for
/// the buffer's lifetime, so its host/device dirty bits say where the current pixels are:
/// in() copies a host-dirty input to the device before the pipeline runs, a pipeline leaves
/// its outputs device-dirty; host code calls to_host() before it reads and host_written()
/// after it writes. The device allocation and every copy go through `hook` (the backend's;
/// null: none).
struct HlBuffer final : detail::Buffer {
  HlBuffer(detail::MemoryCounter& counter, PixelType t, int w, int h, const halide_device_interface_t* device,
           FaultHook* hook);
  ~HlBuffer() override;
  HlBuffer(const HlBuffer&) = delete;
  HlBuffer& operator=(const HlBuffer&) = delete;

  detail::MemoryCounter& counter;
  std::size_t size = 0;  ///< bytes counted in `counter` (the device allocation's, or the host's)
  void* data = nullptr;  ///< host memory
  const halide_device_interface_t* device = nullptr;
  FaultHook* hook = nullptr;

  /// The buffer as a pipeline input: a newer host copy goes to the device here (not inside
  /// the pipeline, so that the copy is the backend's own, counted and checked as one).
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
