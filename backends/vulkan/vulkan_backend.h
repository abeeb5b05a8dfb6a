// backends/vulkan/vulkan_backend.h - the Vulkan compute backend's registry row, plus the
// few hooks its own tests use.
#pragma once

#include <cstddef>

#include "../backend.h"

namespace daa::vulkan {

/// The registry row "vulkan": devices by index ("vulkan:1") or name substring ("vulkan:llvmpipe").
detail::BackendEntry registry_entry();

}  // namespace daa::vulkan

// Hooks for tests/test_vulkan.cpp, as C symbols the tests declare weak, so they build (and
// skip) where this backend is not compiled in. Internal: libdaa does not export them.
extern "C" {
/// Validation-layer warnings and errors seen by every Vulkan instance of this process
/// (the open option validation=1 turns the layer on; the tests assert this stays zero).
std::size_t daa_vulkan_validation_message_count();
/// Allocates and frees one device buffer of `bytes` on a vulkan backend (a
/// daa::detail::Backend*), so a test can drive an allocation failure at any size.
/// Returns 0, or the daa::ErrorCategory + 1 of the daa::Error it caught.
int daa_vulkan_test_allocate(void* backend, std::size_t bytes);
}
