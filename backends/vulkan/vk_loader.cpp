// backends/vulkan/vk_loader.cpp - dlopen("libvulkan.so.1") and the function table (see vk_loader.h).
#include "vk_loader.h"

#include <dlfcn.h>

#include <cstdlib>
#include <mutex>
#include <string>

#include "../backend.h"

namespace daa::vulkan {

#define DAA_VK_DEFINE(name) PFN_##name name = nullptr;
DAA_VK_FUNCTIONS(DAA_VK_DEFINE)
#undef DAA_VK_DEFINE

namespace {
constexpr const char* kLoader = "libvulkan.so.1";
std::mutex g_mutex;
void* g_handle = nullptr;  // kept for the process's lifetime: function pointers point into it

[[noreturn]] void no_loader(const std::string& file, const std::string& why) {
  throw Error(ErrorCategory::unsupported, "no Vulkan loader: " + file + " not found (" + why + ")");
}
}  // namespace

void load_vulkan(const std::string& override_file) {
  const std::string file = override_file.empty() ? kLoader : override_file;
  std::lock_guard<std::mutex> lock(g_mutex);
  if (!override_file.empty()) {
    // The override is tried every time, so that a test can make it fail after a success.
    void* h = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      const char* e = dlerror();
      no_loader(file, e ? e : "dlopen failed");
    }
    if (g_handle) {
      dlclose(h);  // the table already points into the first loader opened
      return;
    }
    g_handle = h;
  } else if (g_handle) {
    return;
  } else {
    g_handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!g_handle) {
      const char* e = dlerror();
      no_loader(file, e ? e : "dlopen failed");
    }
  }
  std::string missing;
#define DAA_VK_LOAD(name)                                      \
  name = reinterpret_cast<PFN_##name>(dlsym(g_handle, #name)); \
  if (!name) missing += std::string(missing.empty() ? "" : ", ") + #name;
  DAA_VK_FUNCTIONS(DAA_VK_LOAD)
#undef DAA_VK_LOAD
  if (!missing.empty()) {
    dlclose(g_handle);
    g_handle = nullptr;
    throw Error(ErrorCategory::unsupported, "no Vulkan loader: " + file + " lacks " + missing + " (Vulkan 1.1 needed)");
  }
}

}  // namespace daa::vulkan
