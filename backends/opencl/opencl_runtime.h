// backends/opencl/opencl_runtime.h - the OpenCL 1.2 plumbing under the backend: device
// enumeration and selection, one context + in-order queue, the program cache (in memory per
// context, on disk per device/driver/source/options), device buffers counted in the
// backend's MemoryCounter, and error translation to daa::Error.
#pragma once

#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120  // the 1.2 API only, as the backend
#endif
#include <CL/cl.h>

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "backends/backend.h"
#include "backends/opencl/embedded_source.h"

namespace daa::opencl {

/// Name of an OpenCL error code ("CL_OUT_OF_RESOURCES").
const char* error_name(cl_int err);

/// Throws daa::Error for err != CL_SUCCESS: allocation failures (CL_MEM_OBJECT_ALLOCATION_FAILURE,
/// CL_OUT_OF_RESOURCES, CL_OUT_OF_HOST_MEMORY, CL_INVALID_BUFFER_SIZE) are out_of_memory, the
/// rest device. `what` names the call.
void check(cl_int err, const std::string& what);

/// One device of one platform, with the limits the launchers size their work by.
struct DeviceDesc {
  cl_platform_id platform = nullptr;
  cl_device_id id = nullptr;
  std::string platform_name, name, vendor, driver, version;
  cl_device_type type = 0;
  std::size_t max_work_group = 1;
  std::size_t max_item[3] = {1, 1, 1};
  cl_ulong local_mem = 0;
  cl_ulong max_alloc = 0;
  cl_ulong global_mem = 0;
  cl_uint compute_units = 1;
  bool is_cpu() const { return (type & CL_DEVICE_TYPE_CPU) != 0; }
  std::string type_name() const;
};

/// Every device of every platform, in platform then device order (the index of `opencl:N`).
/// Throws Error(unsupported) naming what was found when there is no platform or no device.
std::vector<DeviceDesc> enumerate_devices();

/// Picks the device a selector names: "" (first GPU, else the first device), "N" (index) or a
/// substring of the device name. Throws Error(invalid_argument) naming the range / the devices.
DeviceDesc select_device(const std::vector<DeviceDesc>& devices, const std::string& selector);

/// Program cache counters of this process (for tests: a second context must not compile).
struct ProgramCacheStats {
  int source_builds = 0;  ///< programs compiled from OpenCL C
  int binary_loads = 0;   ///< programs loaded from the on-disk cache
  int memory_hits = 0;    ///< program requests served by a context's in-memory cache
};
ProgramCacheStats program_cache_stats();

/// The disk cache folder: $DAA_CACHE_DIR, else $XDG_CACHE_HOME/daa, else ~/.cache/daa
/// (OpenCL binaries go to its opencl/ subfolder; empty when none can be named).
std::string cache_dir();

/// Sets POCL_CACHE_DIR to <cache_dir>/pocl when it is unset, so PoCL's own kernel cache
/// survives between test processes. Must run before the first OpenCL call of the process.
void prepare_environment();

/// A device buffer counted in a MemoryCounter for its whole life.
class DeviceMemory {
 public:
  DeviceMemory() = default;
  /// `faults` (the runtime's test hook) counts the allocation and may fail it as the driver would.
  DeviceMemory(cl_context ctx, std::size_t bytes, detail::MemoryCounter& counter,
               cl_mem_flags flags = CL_MEM_READ_WRITE, detail::FaultPlan* faults = nullptr);
  ~DeviceMemory() { reset(); }
  DeviceMemory(DeviceMemory&& o) noexcept { *this = std::move(o); }
  DeviceMemory& operator=(DeviceMemory&& o) noexcept;
  DeviceMemory(const DeviceMemory&) = delete;
  DeviceMemory& operator=(const DeviceMemory&) = delete;
  void reset();
  cl_mem get() const { return mem_; }
  std::size_t bytes() const { return bytes_; }

 private:
  cl_mem mem_ = nullptr;
  std::size_t bytes_ = 0;
  detail::MemoryCounter* counter_ = nullptr;
};

/// A __local argument of `bytes`.
struct LocalBytes {
  std::size_t bytes;
};

/// The options of an "opencl" open spec (registry_entry declares them): a smaller allocation
/// limit for tests, and forced variants; 0 / "" = the device's own choice.
struct Tuning {
  std::size_t max_alloc_bytes = 0;  ///< lowers CL_DEVICE_MAX_MEM_ALLOC_SIZE
  std::string k1;                   ///< K1 path: local, register, vector
  int k1_rows = 0;                  ///< K1 rows per work-item
  int k1_group = 0;                 ///< K1 work-group width cap
  int k4_fuse = 0;                  ///< K4 sweeps fused per launch (1 = plain path)
  detail::FaultPlan faults;         ///< the test-only fault hook (fail_alloc=N, ...)
};

/// One context and in-order queue on one device, with its program and kernel caches.
class Runtime {
 public:
  Runtime(DeviceDesc device, Tuning tuning);
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  const DeviceDesc& device() const { return device_; }
  const Tuning& tuning() const { return tuning_; }
  cl_context context() const { return context_; }
  cl_command_queue queue() const { return queue_; }
  /// A second in-order queue on the same device for host<->device transfers that overlap the
  /// compute queue's work (FrameStream); synchronised with it by the host.
  cl_command_queue transfer_queue() const { return transfer_queue_; }
  /// Largest single buffer (CL_DEVICE_MAX_MEM_ALLOC_SIZE, lowered by Tuning::max_alloc_bytes).
  std::size_t max_alloc() const { return max_alloc_; }
  /// A buffer that scales with the image size, refused (out_of_memory, naming `what`, the
  /// size and the limit) above max_alloc(), so the test knob behaves like a small device.
  DeviceMemory image_memory(std::size_t bytes, detail::MemoryCounter& counter, const std::string& what,
                            cl_mem_flags flags = CL_MEM_READ_WRITE) const;

  /// The kernel `name` of `source` built with `options` (built once per context; the binary
  /// comes from the disk cache when a previous process built it).
  cl_kernel kernel(const EmbeddedSource& source, const std::string& options, const char* name);

  /// Largest work-group size this kernel may use on this device.
  std::size_t kernel_work_group(cl_kernel k) const;

  /// Enqueues k over `global` (rounded up to `local`), checking the error.
  void launch(cl_kernel k, int dims, const std::size_t* global, const std::size_t* local, const char* what);
  /// The test-only fault hook (backends/faults.h) that allocations, launches and transfers consult.
  detail::FaultPlan& faults() const { return faults_; }
  /// Returns `call()` (a clEnqueue{Read,Write,Copy}Buffer*), or, where the fault hook fails this
  /// transfer, the error a driver gives when it cannot allocate the transfer's resources.
  template <class F>
  cl_int transfer(F&& call) const {
    return faults_.next(detail::FaultKind::transfer) == detail::FaultPlan::Outcome::run
               ? call()
               : CL_MEM_OBJECT_ALLOCATION_FAILURE;
  }
  void finish();
  /// True once the device has failed asynchronously (clFinish error) or the queue/context
  /// became invalid: every later call is refused by the host with "lost its device".
  bool lost() const { return lost_; }

  template <class... A>
  static void set_args(cl_kernel k, const A&... a) {
    cl_uint i = 0;
    (set_arg(k, i++, a), ...);
  }

 private:
  static void set_arg(cl_kernel k, cl_uint i, const DeviceMemory& m) {
    cl_mem v = m.get();
    check(clSetKernelArg(k, i, sizeof(cl_mem), &v), "clSetKernelArg");
  }
  static void set_arg(cl_kernel k, cl_uint i, const LocalBytes& l) {
    check(clSetKernelArg(k, i, l.bytes, nullptr), "clSetKernelArg(local)");
  }
  template <class T>
  static void set_arg(cl_kernel k, cl_uint i, const T& v) {
    // NOLINTNEXTLINE(bugprone-sizeof-expression): a cl_mem argument is passed as its handle's size
    check(clSetKernelArg(k, i, sizeof(T), &v), "clSetKernelArg");
  }
  cl_program program(const EmbeddedSource& source, const std::string& options);

  DeviceDesc device_;
  Tuning tuning_;
  cl_context context_ = nullptr;
  cl_command_queue queue_ = nullptr;
  cl_command_queue transfer_queue_ = nullptr;
  std::size_t max_alloc_ = 0;
  bool lost_ = false;
  mutable detail::FaultPlan faults_;
  std::map<std::string, cl_program> programs_;
  std::map<std::string, cl_kernel> kernels_;
};

}  // namespace daa::opencl
