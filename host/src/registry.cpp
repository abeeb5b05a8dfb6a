// host/src/registry.cpp - the one table of backends (the only place with #if DAA_WITH_*).
#include "../../backends/backend.h"
#include "../../backends/reference/reference.h"
#if DAA_WITH_OPENCL
#include "../../backends/opencl/opencl_backend.h"
#endif
#if DAA_WITH_VULKAN
#include "../../backends/vulkan/vulkan_backend.h"
#endif
#if DAA_WITH_HALIDE
#include "../../backends/halide/halide_backend.h"
#endif

namespace daa::detail {

const std::vector<BackendEntry>& registry() {
  static const std::vector<BackendEntry> entries = [] {
    std::vector<BackendEntry> e;
    e.push_back(reference::registry_entry());
#if DAA_WITH_OPENCL
    e.push_back(opencl::registry_entry());
#endif
#if DAA_WITH_VULKAN
    e.push_back(vulkan::registry_entry());
#endif
#if DAA_WITH_HALIDE
    for (auto& entry : halide::registry_entries()) e.push_back(std::move(entry));
#endif
    return e;
  }();
  return entries;
}

}  // namespace daa::detail
