// backends/vulkan/vk_device.h - RAII over every Vulkan handle the backend uses, the device
// (instance, validation messenger, queue, memory types), device allocations with memory
// accounting, compute kernels with their specialised pipelines, and a command batch that
// records dispatches and copies into one command buffer and submits it.
#pragma once

#include "vk_loader.h"  // VK_NO_PROTOTYPES + the loader opened at run time

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <span>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "../backend.h"

namespace daa::vulkan {

/// "VK_ERROR_OUT_OF_DEVICE_MEMORY", ...
const char* result_name(VkResult r);
/// Throws daa::Error: out_of_memory for the two OOM codes, device otherwise.
[[noreturn]] void fail(VkResult r, const std::string& what);
inline void check(VkResult r, const char* what) {
  if (r != VK_SUCCESS) fail(r, what);
}

/// Owns one device-level handle; destroyed with its device's Destroy function (a reference
/// to the loader's function pointer, read when the handle goes).
template <class T, auto& Destroy>
class Owned {
 public:
  Owned() = default;
  Owned(VkDevice d, T h) : dev_(d), h_(h) {}
  Owned(Owned&& o) noexcept : dev_(o.dev_), h_(std::exchange(o.h_, VK_NULL_HANDLE)) {}
  Owned& operator=(Owned&& o) noexcept {
    if (this != &o) {
      reset();
      dev_ = o.dev_;
      h_ = std::exchange(o.h_, VK_NULL_HANDLE);
    }
    return *this;
  }
  Owned(const Owned&) = delete;
  Owned& operator=(const Owned&) = delete;
  ~Owned() { reset(); }
  void reset() {
    if (h_ != VK_NULL_HANDLE) Destroy(dev_, h_, nullptr);
    h_ = VK_NULL_HANDLE;
  }
  T get() const { return h_; }
  const T* ptr() const { return &h_; }
  explicit operator bool() const { return h_ != VK_NULL_HANDLE; }

 private:
  VkDevice dev_ = VK_NULL_HANDLE;
  T h_ = VK_NULL_HANDLE;
};

using BufferHandle = Owned<VkBuffer, vkDestroyBuffer>;
using MemoryHandle = Owned<VkDeviceMemory, vkFreeMemory>;
using ShaderModule = Owned<VkShaderModule, vkDestroyShaderModule>;
using DescriptorSetLayout = Owned<VkDescriptorSetLayout, vkDestroyDescriptorSetLayout>;
using PipelineLayout = Owned<VkPipelineLayout, vkDestroyPipelineLayout>;
using Pipeline = Owned<VkPipeline, vkDestroyPipeline>;
using DescriptorPool = Owned<VkDescriptorPool, vkDestroyDescriptorPool>;
using CommandPool = Owned<VkCommandPool, vkDestroyCommandPool>;
using Fence = Owned<VkFence, vkDestroyFence>;

/// Instance and device are the two handles not owned by a device.
class InstanceHandle {
 public:
  InstanceHandle() = default;
  explicit InstanceHandle(VkInstance i) : h_(i) {}
  InstanceHandle(InstanceHandle&& o) noexcept : h_(std::exchange(o.h_, VK_NULL_HANDLE)) {}
  InstanceHandle& operator=(InstanceHandle&& o) noexcept {
    std::swap(h_, o.h_);
    return *this;
  }
  ~InstanceHandle() {
    if (h_) vkDestroyInstance(h_, nullptr);
  }
  VkInstance get() const { return h_; }

 private:
  VkInstance h_ = VK_NULL_HANDLE;
};

class DeviceHandle {
 public:
  DeviceHandle() = default;
  DeviceHandle(const DeviceHandle&) = delete;
  /// Takes ownership (only of an empty handle).
  void adopt(VkDevice d) { h_ = d; }
  ~DeviceHandle() {
    if (h_) vkDestroyDevice(h_, nullptr);
  }
  VkDevice get() const { return h_; }

 private:
  VkDevice h_ = VK_NULL_HANDLE;
};

/// Validation messages of one instance (warnings and errors). Outlives the instance.
struct Messages {
  std::atomic<std::size_t> count{0};
  std::mutex mutex;
  std::string text;  ///< the first few messages
};

/// VK_EXT_debug_utils messenger (destroyed through the instance's function pointer).
class Messenger {
 public:
  Messenger(VkInstance instance, Messages* sink);
  Messenger(const Messenger&) = delete;
  ~Messenger();

 private:
  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT h_ = VK_NULL_HANDLE;
};

/// Validation messages seen by every instance of this process (the tests assert zero).
std::size_t total_validation_messages();

/// A VkBuffer with its own VkDeviceMemory, persistently mapped when host-visible. Counted
/// in the backend's memory accounting for its lifetime.
struct Allocation {
  BufferHandle buffer;
  MemoryHandle memory;
  void* mapped = nullptr;
  VkDeviceSize size = 0;      ///< requested bytes
  VkDeviceSize reserved = 0;  ///< VkDeviceMemory bytes (accounted)
  detail::MemoryCounter* counter = nullptr;
  std::set<Allocation*>* live = nullptr;  ///< the device's registry of live allocations
  Allocation() = default;
  Allocation(const Allocation&) = delete;
  ~Allocation() { release(); }
  /// Frees the Vulkan objects now (the object stays, empty).
  void release() {
    if (live) live->erase(this);
    live = nullptr;
    if (counter) counter->remove(reserved);
    counter = nullptr;
    mapped = nullptr;
    buffer.reset();
    memory.reset();
  }
};

class Device;
class Batch;

/// A storage-buffer descriptor: `size` bytes of `a` from `offset` (VK_WHOLE_SIZE: to the end).
/// Converts from an Allocation* (the whole buffer).
struct Binding {
  const Allocation* a = nullptr;
  VkDeviceSize offset = 0;
  VkDeviceSize size = VK_WHOLE_SIZE;
  Binding(const Allocation* whole) : a(whole) {}  // NOLINT: implicit on purpose
  Binding(const Allocation* part, VkDeviceSize off, VkDeviceSize bytes) : a(part), offset(off), size(bytes) {}
};

/// One compute shader: module, descriptor layout (storage buffers 0..n-1), push block, and
/// its pipelines per specialisation (constant_id i = spec[i]; id 0 is the work-group size).
class Kernel {
 public:
  Kernel(Device& device, std::span<const std::uint32_t> spirv, int bindings, std::uint32_t push_bytes,
         const char* name);
  VkPipeline pipeline(const std::vector<std::int32_t>& spec);
  VkPipelineLayout layout() const { return layout_.get(); }
  VkDescriptorSetLayout set_layout() const { return set_layout_.get(); }
  int bindings() const { return bindings_; }
  std::uint32_t push_bytes() const { return push_bytes_; }
  const char* name() const { return name_; }

 private:
  Device& device_;
  ShaderModule module_;
  DescriptorSetLayout set_layout_;
  PipelineLayout layout_;
  int bindings_;
  std::uint32_t push_bytes_;
  const char* name_;
  std::map<std::vector<std::int32_t>, Pipeline> pipelines_;
};

/// The options of a "vulkan" open spec (registry_entry declares them); 0 / "" = the default.
struct Tuning {
  bool validation = false;     ///< the Khronos validation layer, its messages counted
  bool force_staging = false;  ///< staging copies even on unified memory (tests cover both)
  VkDeviceSize max_range = 0;  ///< lowers maxStorageBufferRange (tests of the bands)
  int k1_direct_max = -1;      ///< widest w eroded directly (above: van Herk); -1 = 8
  std::string k4;              ///< K4 path: plain, fused; "" = fused on GPUs, plain on CPUs
  std::string loader;          ///< another libvulkan to open (tests of a missing loader)
  detail::FaultPlan faults;    ///< the test-only fault hook (fail_alloc=N, ...)
};

/// The device a backend runs on.
class Device {
 public:
  /// Every device with a compute queue and Vulkan >= 1.1; throws unsupported with what was found.
  static std::vector<DeviceInfo> probe();
  /// Opens the device `selector` names ("" = first GPU, else first device; "N"; or a
  /// case-insensitive substring of the device name).
  Device(const std::string& selector, Tuning tuning, detail::MemoryCounter& counter);
  ~Device();
  Device(const Device&) = delete;

  VkDevice get() const { return device_.get(); }
  const Tuning& tuning() const { return tuning_; }
  const VkPhysicalDeviceProperties& properties() const { return props_; }
  DeviceInfo info() const;
  bool unified() const { return unified_; }
  bool lost() const { return lost_; }
  std::uint32_t work_group_size() const { return wg_size_; }
  /// The most bytes one descriptor may bind: maxStorageBufferRange, or less where the test
  /// option max_range_bytes lowers it (so the tests split modest frames into bands).
  VkDeviceSize max_range() const { return max_range_; }
  VkDeviceSize offset_alignment() const { return props_.limits.minStorageBufferOffsetAlignment; }
  /// The largest single buffer (maxMemoryAllocationSize, capped so element indices fit int32).
  VkDeviceSize max_buffer_bytes() const { return max_buffer_; }

  /// Storage buffer of `bytes` (>= 4): device-local; mapped when memory is unified.
  /// `host` = a staging buffer (host-visible, coherent). Throws out_of_memory on failure.
  std::unique_ptr<Allocation> allocate(VkDeviceSize bytes, bool host = false);

  /// Validation: throws daa::Error(device) when new messages arrived since the last check.
  void check_messages();

  VkQueue queue() const { return queue_; }
  /// Batches alive now (a frame pipeline keeps its own): released before the device goes.
  std::set<Batch*>& live_batches() { return batches_; }
  VkCommandPool command_pool() const { return cmd_pool_.get(); }
  void mark_lost() { lost_ = true; }
  /// The test-only fault hook (backends/faults.h): allocations, submissions, transfers.
  detail::FaultPlan& faults() { return faults_; }

 private:
  Tuning tuning_;
  detail::MemoryCounter& counter_;
  std::shared_ptr<Messages> messages_;
  InstanceHandle instance_;
  std::unique_ptr<Messenger> messenger_;
  VkPhysicalDevice phys_ = VK_NULL_HANDLE;
  VkPhysicalDeviceProperties props_{};
  VkPhysicalDeviceMemoryProperties mem_props_{};
  DeviceHandle device_;
  VkQueue queue_ = VK_NULL_HANDLE;
  std::uint32_t family_ = 0;
  std::uint32_t device_type_ = 0, staging_type_ = 0;
  bool unified_ = false;
  bool lost_ = false;
  detail::FaultPlan faults_;
  std::uint32_t wg_size_ = 64;
  VkDeviceSize max_range_ = 0, max_buffer_ = 0;
  std::size_t seen_messages_ = 0;
  CommandPool cmd_pool_;
  // Allocations still alive when the device goes (a FitPlan or FramePipeline drops its
  // context before its own state) are released first, so nothing outlives the VkDevice.
  std::set<Allocation*> live_;
  std::set<Batch*> batches_;
};

/// Records dispatches and copies into one command buffer; submit() runs them and waits.
class Batch {
 public:
  explicit Batch(Device& device);
  ~Batch();
  Batch(const Batch&) = delete;

  /// Dispatches `kernel` over `invocations` 1-D invocations (or an explicit 2-D grid of work
  /// groups when groups_y > 0), buffers bound to bindings 0..n-1.
  void dispatch(Kernel& kernel, const std::vector<std::int32_t>& spec, std::initializer_list<Binding> buffers,
                const void* push, std::uint32_t invocations);
  void dispatch_groups(Kernel& kernel, const std::vector<std::int32_t>& spec, std::initializer_list<Binding> buffers,
                       const void* push, std::uint32_t groups_x, std::uint32_t groups_y);
  /// Makes every earlier shader or transfer write visible to every later shader or transfer.
  void barrier();
  void copy(const Allocation& src, const Allocation& dst, VkDeviceSize bytes) { copy(src, 0, dst, 0, bytes); }
  void copy(const Allocation& src, VkDeviceSize src_offset, const Allocation& dst, VkDeviceSize dst_offset,
            VkDeviceSize bytes);
  void fill(const Allocation& dst, VkDeviceSize bytes, std::uint32_t value);
  /// Submits, waits, and starts a fresh command buffer; marks the device lost on DEVICE_LOST.
  void submit() {
    submit_async();
    wait();
  }
  /// Submits with the batch's fence and returns at once (the frame stream's double buffer);
  /// wait() then completes it. Nothing may be recorded in between.
  void submit_async();
  /// Waits for the submitted work (no-op when none), then starts a fresh command buffer.
  void wait();
  bool in_flight() const { return in_flight_; }
  /// Waits and frees the Vulkan objects now (the device is going); the batch is dead after.
  void release();
  bool alive() const { return !released_; }

 private:
  void begin();
  VkDescriptorSet descriptor_set(Kernel& kernel, std::initializer_list<Binding> buffers);
  Device& device_;
  VkCommandBuffer cmd_ = VK_NULL_HANDLE;
  Fence fence_;
  std::vector<DescriptorPool> pools_;
  std::uint32_t pool_left_ = 0;
  using SetKey = std::vector<std::tuple<VkBuffer, VkDeviceSize, VkDeviceSize>>;
  std::map<std::pair<VkDescriptorSetLayout, SetKey>, VkDescriptorSet> sets_;
  bool recorded_ = false;
  std::string kernels_;  ///< the kernels dispatched since begin(), for error messages
  bool in_flight_ = false;
  bool released_ = false;
};

}  // namespace daa::vulkan
