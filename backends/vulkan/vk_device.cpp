// backends/vulkan/vk_device.cpp - instance, device selection, validation, memory, kernels,
// command batches (see vk_device.h).
#include "vk_device.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>

namespace daa::vulkan {
namespace {

std::atomic<std::size_t> g_total_messages{0};

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

VKAPI_ATTR VkBool32 VKAPI_CALL on_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                          VkDebugUtilsMessageTypeFlagsEXT,
                                          const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  if (severity < VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT) return VK_FALSE;
  // The loader reports through the same messenger (e.g. "Found no drivers" when probing a
  // machine without one): that is the probe's answer, not a validation finding.
  if (data && data->pMessageIdName && std::strcmp(data->pMessageIdName, "Loader Message") == 0) return VK_FALSE;
  auto* sink = static_cast<Messages*>(user);
  g_total_messages.fetch_add(1);
  if (sink) {
    sink->count.fetch_add(1);
    std::lock_guard<std::mutex> lock(sink->mutex);
    if (sink->text.size() < 4000) sink->text += std::string(data && data->pMessage ? data->pMessage : "?") + "\n";
  }
  return VK_FALSE;
}

VkDebugUtilsMessengerCreateInfoEXT messenger_info(Messages* sink) {
  VkDebugUtilsMessengerCreateInfoEXT ci{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
  ci.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  ci.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                   VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
  ci.pfnUserCallback = on_message;
  ci.pUserData = sink;
  return ci;
}

std::string icd_note() {
  const char* icd = std::getenv("VK_ICD_FILENAMES");
  if (!icd) icd = std::getenv("VK_DRIVER_FILES");
  return icd ? std::string(" (VK_ICD_FILENAMES=") + icd + ")" : std::string();
}

// An instance, with the validation layer and a messenger chained in when asked for, so
// that messages from vkCreateInstance / vkDestroyInstance are caught too.
InstanceHandle make_instance(Messages* sink, bool validation, const std::string& loader) {
  load_vulkan(loader);  // unsupported "no Vulkan loader: ..." where libvulkan.so.1 is missing
  std::vector<const char*> layers, extensions;
  VkDebugUtilsMessengerCreateInfoEXT dbg = messenger_info(sink);
  if (validation) {
    std::uint32_t n = 0;
    vkEnumerateInstanceLayerProperties(&n, nullptr);
    std::vector<VkLayerProperties> props(n);
    vkEnumerateInstanceLayerProperties(&n, props.data());
    const bool have = std::any_of(props.begin(), props.end(), [](const VkLayerProperties& p) {
      return std::strcmp(p.layerName, kValidationLayer) == 0;
    });
    if (!have)
      throw Error(ErrorCategory::unsupported,
                  "vulkan option validation=1 but the layer VK_LAYER_KHRONOS_validation is not installed "
                  "(Debian: vulkan-validationlayers)");
    layers.push_back(kValidationLayer);
    extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  }
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "daa";
  app.pEngineName = "daa-kernels";
  app.apiVersion = VK_API_VERSION_1_1;
  VkInstanceCreateInfo ci{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  ci.pNext = validation ? &dbg : nullptr;
  ci.pApplicationInfo = &app;
  ci.enabledLayerCount = static_cast<std::uint32_t>(layers.size());
  ci.ppEnabledLayerNames = layers.data();
  ci.enabledExtensionCount = static_cast<std::uint32_t>(extensions.size());
  ci.ppEnabledExtensionNames = extensions.data();
  VkInstance inst = VK_NULL_HANDLE;
  const VkResult r = vkCreateInstance(&ci, nullptr, &inst);
  if (r != VK_SUCCESS)
    throw Error(ErrorCategory::unsupported,
                std::string("no Vulkan driver: vkCreateInstance returned ") + result_name(r) + icd_note());
  return InstanceHandle(inst);
}

struct Candidate {
  VkPhysicalDevice phys;
  VkPhysicalDeviceProperties props;
  std::uint32_t family;
};

// Physical devices usable here (Vulkan >= 1.1 and a compute queue); `seen` lists the others.
std::vector<Candidate> usable_devices(VkInstance inst, std::string& seen) {
  std::uint32_t n = 0;
  vkEnumeratePhysicalDevices(inst, &n, nullptr);
  std::vector<VkPhysicalDevice> phys(n);
  if (n) vkEnumeratePhysicalDevices(inst, &n, phys.data());
  std::vector<Candidate> out;
  for (VkPhysicalDevice p : phys) {
    VkPhysicalDeviceProperties props;
    vkGetPhysicalDeviceProperties(p, &props);
    std::uint32_t nq = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(p, &nq, nullptr);
    std::vector<VkQueueFamilyProperties> q(nq);
    vkGetPhysicalDeviceQueueFamilyProperties(p, &nq, q.data());
    std::int64_t family = -1;
    for (std::uint32_t i = 0; i < nq && family < 0; ++i)
      if (q[i].queueFlags & VK_QUEUE_COMPUTE_BIT) family = i;
    if (props.apiVersion < VK_API_VERSION_1_1 || family < 0) {
      seen += std::string(seen.empty() ? "" : ", ") + props.deviceName +
              (family < 0 ? " (no compute queue)" : " (Vulkan < 1.1)");
      continue;
    }
    out.push_back({p, props, static_cast<std::uint32_t>(family)});
  }
  return out;
}

const char* type_name(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU:
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU:
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU:
      return "gpu";
    case VK_PHYSICAL_DEVICE_TYPE_CPU:
      return "cpu";
    default:
      return "other";
  }
}

std::string version_string(std::uint32_t v) {
  return std::to_string(VK_API_VERSION_MAJOR(v)) + "." + std::to_string(VK_API_VERSION_MINOR(v)) + "." +
         std::to_string(VK_API_VERSION_PATCH(v));
}

DeviceInfo info_of(const VkPhysicalDeviceProperties& p) {
  return {p.deviceName, std::to_string(p.vendorID),
          "Vulkan " + version_string(p.apiVersion) + ", driver " + std::to_string(p.driverVersion),
          type_name(p.deviceType)};
}

}  // namespace

const char* result_name(VkResult r) {
  switch (r) {
    case VK_SUCCESS:
      return "VK_SUCCESS";
    case VK_NOT_READY:
      return "VK_NOT_READY";
    case VK_TIMEOUT:
      return "VK_TIMEOUT";
    case VK_ERROR_OUT_OF_HOST_MEMORY:
      return "VK_ERROR_OUT_OF_HOST_MEMORY";
    case VK_ERROR_OUT_OF_DEVICE_MEMORY:
      return "VK_ERROR_OUT_OF_DEVICE_MEMORY";
    case VK_ERROR_INITIALIZATION_FAILED:
      return "VK_ERROR_INITIALIZATION_FAILED";
    case VK_ERROR_DEVICE_LOST:
      return "VK_ERROR_DEVICE_LOST";
    case VK_ERROR_MEMORY_MAP_FAILED:
      return "VK_ERROR_MEMORY_MAP_FAILED";
    case VK_ERROR_LAYER_NOT_PRESENT:
      return "VK_ERROR_LAYER_NOT_PRESENT";
    case VK_ERROR_EXTENSION_NOT_PRESENT:
      return "VK_ERROR_EXTENSION_NOT_PRESENT";
    case VK_ERROR_FEATURE_NOT_PRESENT:
      return "VK_ERROR_FEATURE_NOT_PRESENT";
    case VK_ERROR_INCOMPATIBLE_DRIVER:
      return "VK_ERROR_INCOMPATIBLE_DRIVER";
    case VK_ERROR_TOO_MANY_OBJECTS:
      return "VK_ERROR_TOO_MANY_OBJECTS";
    case VK_ERROR_FORMAT_NOT_SUPPORTED:
      return "VK_ERROR_FORMAT_NOT_SUPPORTED";
    case VK_ERROR_OUT_OF_POOL_MEMORY:
      return "VK_ERROR_OUT_OF_POOL_MEMORY";
    case VK_ERROR_INVALID_SHADER_NV:
      return "VK_ERROR_INVALID_SHADER_NV";
    default:
      return "VkResult(other)";
  }
}

void fail(VkResult r, const std::string& what) {
  const std::string msg = "vulkan: " + what + " failed: " + result_name(r);
  if (r == VK_ERROR_OUT_OF_DEVICE_MEMORY || r == VK_ERROR_OUT_OF_HOST_MEMORY)
    throw Error(ErrorCategory::out_of_memory, msg);
  throw Error(ErrorCategory::device, msg);
}

std::size_t total_validation_messages() { return g_total_messages.load(); }

Messenger::Messenger(VkInstance instance, Messages* sink) : instance_(instance) {
  auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
      vkGetInstanceProcAddr(instance, "vkCreateDebugUtilsMessengerEXT"));
  if (!create) throw Error(ErrorCategory::unsupported, "vulkan: VK_EXT_debug_utils is missing");
  const VkDebugUtilsMessengerCreateInfoEXT ci = messenger_info(sink);
  check(create(instance, &ci, nullptr, &h_), "vkCreateDebugUtilsMessengerEXT");
}

Messenger::~Messenger() {
  if (!h_) return;
  auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
      vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
  if (destroy) destroy(instance_, h_, nullptr);
}

// ---------------------------------------------------------------- Device

std::vector<DeviceInfo> Device::probe() {
  Messages sink;
  InstanceHandle inst = make_instance(&sink, false, "");
  std::string seen;
  const auto devices = usable_devices(inst.get(), seen);
  if (devices.empty())
    throw Error(ErrorCategory::unsupported,
                "Vulkan loader found but no usable device" +
                    (seen.empty() ? std::string(" (0 physical devices)") : " (found: " + seen + ")") + icd_note());
  std::vector<DeviceInfo> out;
  for (const auto& d : devices) out.push_back(info_of(d.props));
  return out;
}

Device::Device(const std::string& selector, Tuning tuning, detail::MemoryCounter& counter)
    : tuning_(std::move(tuning)), counter_(counter), messages_(std::make_shared<Messages>()), faults_(tuning_.faults) {
  instance_ = make_instance(messages_.get(), tuning_.validation, tuning_.loader);
  if (tuning_.validation) messenger_ = std::make_unique<Messenger>(instance_.get(), messages_.get());

  std::string seen;
  const auto devices = usable_devices(instance_.get(), seen);
  if (devices.empty())
    throw Error(ErrorCategory::unsupported,
                "Vulkan loader found but no usable device" +
                    (seen.empty() ? std::string(" (0 physical devices)") : " (found: " + seen + ")") + icd_note());
  std::vector<std::string> names;
  std::size_t preferred = devices.size();  // the first GPU, else the first device
  for (std::size_t i = 0; i < devices.size(); ++i) {
    names.push_back(devices[i].props.deviceName);
    if (preferred == devices.size() && std::string(type_name(devices[i].props.deviceType)) == "gpu") preferred = i;
  }
  const Candidate* chosen =
      &devices[detail::pick_device("vulkan", names, preferred == devices.size() ? 0 : preferred, selector)];
  phys_ = chosen->phys;
  props_ = chosen->props;
  family_ = chosen->family;
  vkGetPhysicalDeviceMemoryProperties(phys_, &mem_props_);

  // Memory: unified (one device-local, host-visible, coherent type, as on lavapipe and
  // embedded GPUs) is used directly; otherwise device-local buffers with staging copies.
  // The option force_staging=1 takes the staging path anyway (the tests cover both).
  const auto find_type = [&](VkMemoryPropertyFlags want, VkMemoryPropertyFlags prefer) -> std::int64_t {
    std::int64_t best = -1;
    for (std::uint32_t i = 0; i < mem_props_.memoryTypeCount; ++i) {
      const auto f = mem_props_.memoryTypes[i].propertyFlags;
      if ((f & want) != want) continue;
      if (best < 0 || ((f & prefer) == prefer && (mem_props_.memoryTypes[best].propertyFlags & prefer) != prefer))
        best = i;
    }
    return best;
  };
  const VkMemoryPropertyFlags host_bits = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  const std::int64_t uni = find_type(VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | host_bits, 0);
  const std::int64_t dev = find_type(VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, 0);
  const std::int64_t stage = find_type(host_bits, VK_MEMORY_PROPERTY_HOST_CACHED_BIT);
  if (stage < 0)
    throw Error(ErrorCategory::unsupported,
                std::string("vulkan: device '") + props_.deviceName + "' has no host-visible coherent memory");
  unified_ = uni >= 0 && !tuning_.force_staging;
  device_type_ = static_cast<std::uint32_t>(unified_ ? uni : (dev >= 0 ? dev : stage));
  staging_type_ = static_cast<std::uint32_t>(stage);

  const float priority = 1.0f;
  VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  qci.queueFamilyIndex = family_;
  qci.queueCount = 1;
  qci.pQueuePriorities = &priority;
  VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  dci.queueCreateInfoCount = 1;
  dci.pQueueCreateInfos = &qci;
  VkDevice d = VK_NULL_HANDLE;
  check(vkCreateDevice(phys_, &dci, nullptr, &d), "vkCreateDevice");
  device_.adopt(d);
  vkGetDeviceQueue(d, family_, 0, &queue_);

  VkCommandPoolCreateInfo pci{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pci.queueFamilyIndex = family_;
  VkCommandPool pool = VK_NULL_HANDLE;
  check(vkCreateCommandPool(d, &pci, nullptr, &pool), "vkCreateCommandPool");
  cmd_pool_ = CommandPool(d, pool);

  // Work-group size from the device's limits: 64 where allowed (a multiple of every
  // subgroup size seen, 8 or 16 on lavapipe).
  wg_size_ = std::min<std::uint32_t>(
      {64u, props_.limits.maxComputeWorkGroupSize[0], props_.limits.maxComputeWorkGroupInvocations});

  // Buffers may exceed the descriptor range: kernels bind bands of rows (see bands.h).
  max_range_ = props_.limits.maxStorageBufferRange;
  if (tuning_.max_range > 0) max_range_ = std::clamp<VkDeviceSize>(tuning_.max_range, 4096, max_range_);
  VkPhysicalDeviceMaintenance3Properties m3{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MAINTENANCE_3_PROPERTIES};
  VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  p2.pNext = &m3;
  vkGetPhysicalDeviceProperties2(phys_, &p2);
  max_buffer_ = std::min<VkDeviceSize>(m3.maxMemoryAllocationSize, 0x7fffffffu);
  check_messages();
}

Device::~Device() {
  if (device_.get()) vkDeviceWaitIdle(device_.get());
  while (!batches_.empty()) (*batches_.begin())->release();
  while (!live_.empty()) (*live_.begin())->release();
  cmd_pool_.reset();
}

DeviceInfo Device::info() const { return info_of(props_); }

std::unique_ptr<Allocation> Device::allocate(VkDeviceSize bytes, bool host) {
  auto a = std::make_unique<Allocation>();
  a->size = std::max<VkDeviceSize>(bytes, 4);
  VkBufferCreateInfo bci{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  bci.size = a->size;
  bci.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  bci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  VkBuffer b = VK_NULL_HANDLE;
  check(vkCreateBuffer(get(), &bci, nullptr, &b), "vkCreateBuffer");
  a->buffer = BufferHandle(get(), b);
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(get(), b, &req);
  const std::uint32_t type = host ? staging_type_ : device_type_;
  if (!(req.memoryTypeBits & (1u << type)))
    throw Error(ErrorCategory::unsupported, "vulkan: buffer memory cannot use the chosen memory type");
  const std::string what = "allocating " + std::to_string(req.size) + " bytes of device memory";
  const VkDeviceSize heap = mem_props_.memoryHeaps[mem_props_.memoryTypes[type].heapIndex].size;
  if (req.size > heap) fail(VK_ERROR_OUT_OF_DEVICE_MEMORY, what + " (heap holds " + std::to_string(heap) + ")");
  VkMemoryAllocateInfo mai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  mai.allocationSize = req.size;
  mai.memoryTypeIndex = type;
  VkDeviceMemory m = VK_NULL_HANDLE;
  VkResult r = VK_ERROR_OUT_OF_DEVICE_MEMORY;  // what an injected fault returns
  if (faults_.next(detail::FaultKind::allocation) == detail::FaultPlan::Outcome::run)
    r = vkAllocateMemory(get(), &mai, nullptr, &m);
  check(r, what.c_str());
  a->memory = MemoryHandle(get(), m);
  check(vkBindBufferMemory(get(), b, m, 0), "vkBindBufferMemory");
  const VkMemoryPropertyFlags flags = mem_props_.memoryTypes[type].propertyFlags;
  if (flags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT)
    check(vkMapMemory(get(), m, 0, VK_WHOLE_SIZE, 0, &a->mapped), "vkMapMemory");
  if (!host && !unified_) a->mapped = nullptr;  // staging path: the host never touches it
  a->reserved = req.size;
  a->counter = &counter_;
  counter_.add(a->reserved);
  a->live = &live_;
  live_.insert(a.get());
  return a;
}

void Device::check_messages() {
  const std::size_t n = messages_->count.load();
  if (n == seen_messages_) return;
  seen_messages_ = n;
  std::string text;
  {
    std::lock_guard<std::mutex> lock(messages_->mutex);
    text = messages_->text;
  }
  throw Error(ErrorCategory::device, "vulkan validation reported " + std::to_string(n) + " message(s): " + text);
}

// ---------------------------------------------------------------- Kernel

Kernel::Kernel(Device& device, std::span<const std::uint32_t> spirv, int bindings, std::uint32_t push_bytes,
               const char* name)
    : device_(device), bindings_(bindings), push_bytes_(push_bytes), name_(name) {
  VkShaderModuleCreateInfo mci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  mci.codeSize = spirv.size() * sizeof(std::uint32_t);
  mci.pCode = spirv.data();
  VkShaderModule m = VK_NULL_HANDLE;
  check(vkCreateShaderModule(device.get(), &mci, nullptr, &m), (std::string("vkCreateShaderModule ") + name).c_str());
  module_ = ShaderModule(device.get(), m);

  std::vector<VkDescriptorSetLayoutBinding> b(bindings);
  for (int i = 0; i < bindings; ++i) {
    b[i].binding = i;
    b[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    b[i].descriptorCount = 1;
    b[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
  }
  VkDescriptorSetLayoutCreateInfo lci{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  lci.bindingCount = bindings;
  lci.pBindings = b.data();
  VkDescriptorSetLayout sl = VK_NULL_HANDLE;
  check(vkCreateDescriptorSetLayout(device.get(), &lci, nullptr, &sl), "vkCreateDescriptorSetLayout");
  set_layout_ = DescriptorSetLayout(device.get(), sl);

  VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes};
  VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  pli.setLayoutCount = 1;
  pli.pSetLayouts = &sl;
  pli.pushConstantRangeCount = push_bytes ? 1 : 0;
  pli.pPushConstantRanges = &range;
  VkPipelineLayout pl = VK_NULL_HANDLE;
  check(vkCreatePipelineLayout(device.get(), &pli, nullptr, &pl), "vkCreatePipelineLayout");
  layout_ = PipelineLayout(device.get(), pl);
}

VkPipeline Kernel::pipeline(const std::vector<std::int32_t>& spec) {
  auto it = pipelines_.find(spec);
  if (it != pipelines_.end()) return it->second.get();
  std::vector<VkSpecializationMapEntry> entries(spec.size());
  for (std::size_t i = 0; i < spec.size(); ++i)
    entries[i] = {static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(i * 4), 4};
  VkSpecializationInfo si{static_cast<std::uint32_t>(entries.size()), entries.data(), spec.size() * 4, spec.data()};
  VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  ci.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
  ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  ci.stage.module = module_.get();
  ci.stage.pName = "main";
  ci.stage.pSpecializationInfo = &si;
  ci.layout = layout_.get();
  VkPipeline p = VK_NULL_HANDLE;
  const VkResult r = vkCreateComputePipelines(device_.get(), VK_NULL_HANDLE, 1, &ci, nullptr, &p);
  if (r != VK_SUCCESS)
    throw Error(ErrorCategory::device, std::string("vulkan: device '") + device_.properties().deviceName +
                                           "' rejected shader " + name_ + ": " + result_name(r));
  return pipelines_.emplace(spec, Pipeline(device_.get(), p)).first->second.get();
}

// ---------------------------------------------------------------- Batch

Batch::Batch(Device& device) : device_(device) {
  VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  ai.commandPool = device.command_pool();
  ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ai.commandBufferCount = 1;
  check(vkAllocateCommandBuffers(device.get(), &ai, &cmd_), "vkAllocateCommandBuffers");
  VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VkFence f = VK_NULL_HANDLE;
  const VkResult r = vkCreateFence(device.get(), &fci, nullptr, &f);
  if (r != VK_SUCCESS) {
    vkFreeCommandBuffers(device.get(), device.command_pool(), 1, &cmd_);
    fail(r, "vkCreateFence");
  }
  fence_ = Fence(device.get(), f);
  device.live_batches().insert(this);
  begin();
}

Batch::~Batch() { release(); }

void Batch::release() {
  if (released_) return;  // by the device, which may be gone now
  released_ = true;
  device_.live_batches().erase(this);
  // Work still queued (a stream dropped mid-flight) must end before its buffers go.
  if (in_flight_) vkWaitForFences(device_.get(), 1, fence_.ptr(), VK_TRUE, UINT64_MAX);
  in_flight_ = false;
  if (cmd_) vkFreeCommandBuffers(device_.get(), device_.command_pool(), 1, &cmd_);
  cmd_ = VK_NULL_HANDLE;
  fence_.reset();
  sets_.clear();
  pools_.clear();
}

void Batch::begin() {
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  check(vkBeginCommandBuffer(cmd_, &bi), "vkBeginCommandBuffer");
  recorded_ = false;
  kernels_.clear();
}

VkDescriptorSet Batch::descriptor_set(Kernel& kernel, std::initializer_list<Binding> buffers) {
  SetKey key;
  for (const Binding& b : buffers) key.emplace_back(b.a->buffer.get(), b.offset, b.size);
  auto it = sets_.find({kernel.set_layout(), key});
  if (it != sets_.end()) return it->second;
  constexpr std::uint32_t kSetsPerPool = 64, kMaxBindings = 8;
  if (pool_left_ == 0) {
    VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, kSetsPerPool * kMaxBindings};
    VkDescriptorPoolCreateInfo pci{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    pci.maxSets = kSetsPerPool;
    pci.poolSizeCount = 1;
    pci.pPoolSizes = &size;
    VkDescriptorPool pool = VK_NULL_HANDLE;
    check(vkCreateDescriptorPool(device_.get(), &pci, nullptr, &pool), "vkCreateDescriptorPool");
    pools_.emplace_back(device_.get(), pool);
    pool_left_ = kSetsPerPool;
  }
  VkDescriptorSetLayout layout = kernel.set_layout();
  VkDescriptorSetAllocateInfo ai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  ai.descriptorPool = pools_.back().get();
  ai.descriptorSetCount = 1;
  ai.pSetLayouts = &layout;
  VkDescriptorSet set = VK_NULL_HANDLE;
  check(vkAllocateDescriptorSets(device_.get(), &ai, &set), "vkAllocateDescriptorSets");
  --pool_left_;
  std::vector<VkDescriptorBufferInfo> infos;
  for (const Binding& b : buffers) {
    const VkDeviceSize size = b.size == VK_WHOLE_SIZE ? b.a->size - b.offset : b.size;
    if (size > device_.max_range() || b.offset % device_.offset_alignment() != 0)
      throw Error(ErrorCategory::device, std::string("vulkan: kernel ") + kernel.name() + " would bind " +
                                             std::to_string(size) + " bytes at offset " + std::to_string(b.offset) +
                                             ", beyond the descriptor range " + std::to_string(device_.max_range()) +
                                             " (a banding bug)");
    infos.push_back({b.a->buffer.get(), b.offset, size});
  }
  std::vector<VkWriteDescriptorSet> writes(infos.size());
  for (std::size_t i = 0; i < infos.size(); ++i) {
    writes[i] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    writes[i].dstSet = set;
    writes[i].dstBinding = static_cast<std::uint32_t>(i);
    writes[i].descriptorCount = 1;
    writes[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    writes[i].pBufferInfo = &infos[i];
  }
  vkUpdateDescriptorSets(device_.get(), static_cast<std::uint32_t>(writes.size()), writes.data(), 0, nullptr);
  sets_.emplace(std::make_pair(layout, key), set);
  return set;
}

void Batch::dispatch_groups(Kernel& kernel, const std::vector<std::int32_t>& spec,
                            std::initializer_list<Binding> buffers, const void* push, std::uint32_t groups_x,
                            std::uint32_t groups_y) {
  if (static_cast<int>(buffers.size()) != kernel.bindings())
    throw Error(ErrorCategory::device,
                std::string("vulkan: kernel ") + kernel.name() + " bound with a wrong buffer count");
  const VkPipeline p = kernel.pipeline(spec);
  const VkDescriptorSet set = descriptor_set(kernel, buffers);
  vkCmdBindPipeline(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, p);
  vkCmdBindDescriptorSets(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, kernel.layout(), 0, 1, &set, 0, nullptr);
  if (kernel.push_bytes())
    vkCmdPushConstants(cmd_, kernel.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, kernel.push_bytes(), push);
  vkCmdDispatch(cmd_, groups_x, groups_y, 1);
  recorded_ = true;
  if (kernels_.find(kernel.name()) == std::string::npos)
    kernels_ += std::string(kernels_.empty() ? "" : ", ") + kernel.name();
}

void Batch::dispatch(Kernel& kernel, const std::vector<std::int32_t>& spec, std::initializer_list<Binding> buffers,
                     const void* push, std::uint32_t invocations) {
  const std::uint32_t wg = static_cast<std::uint32_t>(spec.at(0));
  const std::uint32_t groups = std::max<std::uint32_t>(1, (invocations + wg - 1) / wg);
  // Shaders linearise (x, y) as x + y * groups_x * wg and skip ids past the end.
  const std::uint32_t max_x = device_.properties().limits.maxComputeWorkGroupCount[0];
  const std::uint32_t gx = std::min(groups, max_x);
  dispatch_groups(kernel, spec, buffers, push, gx, (groups + gx - 1) / gx);
}

void Batch::barrier() {
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                     VK_ACCESS_TRANSFER_WRITE_BIT;
  const VkPipelineStageFlags stages = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
  vkCmdPipelineBarrier(cmd_, stages, stages, 0, 1, &mb, 0, nullptr, 0, nullptr);
}

void Batch::copy(const Allocation& src, VkDeviceSize src_offset, const Allocation& dst, VkDeviceSize dst_offset,
                 VkDeviceSize bytes) {
  VkBufferCopy region{src_offset, dst_offset, bytes};
  vkCmdCopyBuffer(cmd_, src.buffer.get(), dst.buffer.get(), 1, &region);
  recorded_ = true;
}

void Batch::fill(const Allocation& dst, VkDeviceSize bytes, std::uint32_t value) {
  vkCmdFillBuffer(cmd_, dst.buffer.get(), 0, bytes, value);
  recorded_ = true;
}

void Batch::submit_async() {
  // A fence wait alone does not make device writes visible to the host (spec, 7.3): end
  // with a barrier to the host stage, since the host reads mapped memory afterwards.
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
  check(vkEndCommandBuffer(cmd_), "vkEndCommandBuffer");
  // Host writes to mapped memory before the submit are visible to it (vkQueueSubmit is a
  // host-write barrier); the fence wait makes device writes visible to the host after.
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &cmd_;
  // The test hook counts a submission with dispatches as a launch, one of copies alone as a
  // transfer, and answers for a failing one as a driver does.
  const bool launch = !kernels_.empty();
  VkResult r = VK_SUCCESS;
  switch (device_.faults().next(launch ? detail::FaultKind::launch : detail::FaultKind::transfer)) {
    case detail::FaultPlan::Outcome::run:
      r = vkQueueSubmit(device_.queue(), 1, &si, fence_.get());
      break;
    case detail::FaultPlan::Outcome::fail:
      r = VK_ERROR_OUT_OF_DEVICE_MEMORY;
      break;
    case detail::FaultPlan::Outcome::lose:
      r = VK_ERROR_DEVICE_LOST;
      break;
  }
  if (r == VK_ERROR_DEVICE_LOST) device_.mark_lost();
  if (r != VK_SUCCESS)
    fail(r, launch ? "vkQueueSubmit(kernels " + kernels_ + ")" : std::string("vkQueueSubmit(transfer copies)"));
  in_flight_ = true;
}

void Batch::wait() {
  if (!in_flight_) return;
  in_flight_ = false;
  const VkResult r = vkWaitForFences(device_.get(), 1, fence_.ptr(), VK_TRUE, UINT64_MAX);
  if (r == VK_ERROR_DEVICE_LOST) device_.mark_lost();
  check(r, "running a command buffer");
  check(vkResetFences(device_.get(), 1, fence_.ptr()), "vkResetFences");
  check(vkResetCommandBuffer(cmd_, 0), "vkResetCommandBuffer");
  sets_.clear();
  pools_.clear();
  pool_left_ = 0;
  begin();
  device_.check_messages();
}

}  // namespace daa::vulkan
