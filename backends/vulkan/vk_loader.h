// backends/vulkan/vk_loader.h - the Vulkan loader, opened at run time. The library does not
// link libvulkan: VK_NO_PROTOTYPES hides the loader's prototypes and every core function
// the backend calls is a pointer of the same name in daa::vulkan, filled by dlsym from
// libvulkan.so.1 (the loader exports every Vulkan 1.1 core entry point as a trampoline valid
// for every instance). Extension functions still come from vkGetInstanceProcAddr. A machine
// without the loader gets `unsupported` from the registry; every other backend still runs.
#pragma once

#include <string>

#ifndef VK_NO_PROTOTYPES
#define VK_NO_PROTOTYPES
#endif
#include <vulkan/vulkan.h>

namespace daa::vulkan {

// X(name): every core function the backend calls.
// clang-format off
#define DAA_VK_FUNCTIONS(X)                                                                                   \
  X(vkGetInstanceProcAddr) X(vkCreateInstance) X(vkDestroyInstance) X(vkEnumerateInstanceLayerProperties)      \
  X(vkEnumeratePhysicalDevices) X(vkGetPhysicalDeviceProperties) X(vkGetPhysicalDeviceProperties2)             \
  X(vkGetPhysicalDeviceQueueFamilyProperties) X(vkGetPhysicalDeviceMemoryProperties) X(vkCreateDevice)         \
  X(vkDestroyDevice) X(vkGetDeviceQueue) X(vkDeviceWaitIdle) X(vkCreateBuffer) X(vkDestroyBuffer)              \
  X(vkGetBufferMemoryRequirements) X(vkAllocateMemory) X(vkFreeMemory) X(vkBindBufferMemory) X(vkMapMemory)    \
  X(vkCreateShaderModule) X(vkDestroyShaderModule) X(vkCreateDescriptorSetLayout)                              \
  X(vkDestroyDescriptorSetLayout) X(vkCreatePipelineLayout) X(vkDestroyPipelineLayout)                         \
  X(vkCreateComputePipelines) X(vkDestroyPipeline) X(vkCreateDescriptorPool) X(vkDestroyDescriptorPool)        \
  X(vkAllocateDescriptorSets) X(vkUpdateDescriptorSets) X(vkCreateCommandPool) X(vkDestroyCommandPool)         \
  X(vkAllocateCommandBuffers) X(vkFreeCommandBuffers) X(vkBeginCommandBuffer) X(vkEndCommandBuffer)            \
  X(vkResetCommandBuffer) X(vkCmdBindPipeline) X(vkCmdBindDescriptorSets) X(vkCmdPushConstants)                \
  X(vkCmdDispatch) X(vkCmdPipelineBarrier) X(vkCmdCopyBuffer) X(vkCmdFillBuffer) X(vkCreateFence)              \
  X(vkDestroyFence) X(vkResetFences) X(vkWaitForFences) X(vkQueueSubmit)

// clang-format on
#define DAA_VK_DECLARE(name) extern PFN_##name name;
DAA_VK_FUNCTIONS(DAA_VK_DECLARE)
#undef DAA_VK_DECLARE

/// Opens the loader (once; every later call returns at once) and fills the pointers above.
/// Throws daa::Error(unsupported) "no Vulkan loader: libvulkan.so.1 not found (...)" when it
/// cannot be opened or lacks a function. `file` (the backend's loader option) names another
/// file to open, tried on every call (the tests point it at a missing one).
void load_vulkan(const std::string& file = "");

}  // namespace daa::vulkan
