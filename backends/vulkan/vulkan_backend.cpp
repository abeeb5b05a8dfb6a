// backends/vulkan/vulkan_backend.cpp - device images (upload/download), limits, the
// registry row. The kernels are launched from launch_<kernel>.cpp.
#include <algorithm>
#include <cstring>

#include "spirv/fit.h"
#include "spirv/horn_schunck.h"
#include "spirv/horn_schunck_derivatives.h"
#include "spirv/horn_schunck_finish.h"
#include "spirv/horn_schunck_fused.h"
#include "spirv/horn_schunck_jacobi.h"
#include "spirv/morph.h"
#include "spirv/select.h"
#include "vulkan_internal.h"

namespace daa::vulkan {

VulkanBackend::VulkanBackend(const std::string& selector, Tuning tuning)
    : dev_(selector, std::move(tuning), memory_),
      morph_k_(dev_, kSpirv_morph, 3, 16, "morph"),
      select_k_(dev_, kSpirv_select, 3, 28, "select"),
      fit_k_(dev_, kSpirv_fit, 4, 20, "fit"),
      hs_derivatives_k_(dev_, kSpirv_horn_schunck_derivatives, 5, 12, "horn_schunck_derivatives"),
      hs_step_k_(dev_, kSpirv_horn_schunck, 7, 24, "horn_schunck"),
      hs_jacobi_k_(dev_, kSpirv_horn_schunck_jacobi, 7, 16, "horn_schunck_jacobi"),
      hs_fused_k_(dev_, kSpirv_horn_schunck_fused, 7, 20, "horn_schunck_fused"),
      hs_finish_k_(dev_, kSpirv_horn_schunck_finish, 4, 20, "horn_schunck_finish") {
  dev_.check_messages();
}

VulkanBackend::~VulkanBackend() = default;

detail::Limits VulkanBackend::limits() const {
  // Each image is one allocation; one above the descriptor range is banded.
  return {static_cast<std::size_t>(dev_.max_buffer_bytes()), static_cast<std::size_t>(dev_.max_range()),
          ErrorCategory::unsupported, "descriptor range (maxStorageBufferRange)"};
}

void VulkanBackend::copy_rows(const detail::Buffer& src, int y0, int y1, detail::Buffer& dst, int dst_y) {
  const ImageBuffer &s = image(src), &d = image(dst);
  const VkDeviceSize row = row_pitch(s.type, s.width);
  Batch batch(dev_);
  batch.copy(*s.mem, row * static_cast<VkDeviceSize>(y0), *d.mem, row * static_cast<VkDeviceSize>(dst_y),
             row * static_cast<VkDeviceSize>(y1 - y0));
  batch.submit();
}

std::unique_ptr<detail::Buffer> VulkanBackend::allocate(PixelType type, int width, int height) {
  auto b = std::make_unique<ImageBuffer>();
  b->type = type;
  b->width = width;
  b->height = height;
  b->stride = (width + kRowAlign - 1) / kRowAlign * kRowAlign;
  const std::size_t bytes = b->device_bytes();
  // The host checked the unpadded size against limits(); row padding adds < 16 pixels a row.
  if (bytes > limits().max_buffer_bytes)
    throw Error(ErrorCategory::unsupported, "vulkan: a " + std::string(to_string(type)) + " " + std::to_string(width) +
                                                "x" + std::to_string(height) + " image needs " + std::to_string(bytes) +
                                                " bytes with rows padded to 16 pixels, above the buffer limit " +
                                                std::to_string(dev_.max_buffer_bytes()) + " (maxMemoryAllocationSize)");
  b->mem = dev_.allocate(bytes);
  b->over_range = bytes > dev_.max_range();
  return b;
}

namespace {
template <class F>
void for_rows(int height, F&& f) {
  for (int y = 0; y < height; ++y) f(y);
}
}  // namespace

void VulkanBackend::upload(ConstImageView src, detail::Buffer& dst) {
  ImageBuffer& b = image(dst);
  const std::size_t ps = pixel_size(src.type), row = ps * src.width, drow = ps * b.stride;
  auto write = [&](unsigned char* p) {
    for_rows(src.height, [&](int y) {
      std::memcpy(p + y * drow, static_cast<const unsigned char*>(src.data) + y * src.stride * ps, row);
    });
  };
  if (b.mem->mapped) {
    mapped_transfer("an image upload");
    write(static_cast<unsigned char*>(b.mem->mapped));
  } else {
    auto staging = dev_.allocate(b.device_bytes(), true);
    write(static_cast<unsigned char*>(staging->mapped));
    Batch batch(dev_);
    batch.copy(*staging, *b.mem, b.device_bytes());
    batch.submit();
  }
  dev_.check_messages();
}

void VulkanBackend::mapped_transfer(const char* what) {
  if (dev_.faults().next(detail::FaultKind::transfer) != detail::FaultPlan::Outcome::run)
    fail(VK_ERROR_OUT_OF_DEVICE_MEMORY, std::string(what) + " (transfer through mapped memory)");
}

void VulkanBackend::write(const Allocation& a, const void* src, std::size_t bytes) {
  if (a.mapped) {
    mapped_transfer("a buffer write");
    std::memcpy(a.mapped, src, bytes);
  } else {
    auto staging = dev_.allocate(bytes, true);
    std::memcpy(staging->mapped, src, bytes);
    Batch batch(dev_);
    batch.copy(*staging, a, bytes);
    batch.submit();
  }
}

void VulkanBackend::read(const Allocation& a, std::size_t bytes, void* dst) {
  if (a.mapped) {
    mapped_transfer("a buffer read");
    std::memcpy(dst, a.mapped, bytes);
  } else {
    auto staging = dev_.allocate(bytes, true);
    Batch batch(dev_);
    batch.copy(a, *staging, bytes);
    batch.submit();
    std::memcpy(dst, staging->mapped, bytes);
  }
}

void VulkanBackend::download(const detail::Buffer& src, ImageView dst) {
  const ImageBuffer& b = image(src);
  const std::size_t ps = pixel_size(b.type), row = ps * b.width, drow = ps * b.stride;
  auto take = [&](const unsigned char* p) {
    for_rows(b.height, [&](int y) {
      std::memcpy(static_cast<unsigned char*>(dst.data) + y * dst.stride * ps, p + y * drow, row);
    });
  };
  if (b.mem->mapped) {
    mapped_transfer("an image download");
    take(static_cast<const unsigned char*>(b.mem->mapped));
  } else {
    auto staging = dev_.allocate(b.device_bytes(), true);
    Batch batch(dev_);
    batch.copy(*b.mem, *staging, b.device_bytes());
    batch.submit();
    take(static_cast<const unsigned char*>(staging->mapped));
  }
  dev_.check_messages();
}

detail::BackendEntry registry_entry() {
  detail::BackendEntry e;
  e.name = "vulkan";
  e.priority = 5;
  e.probe = [] { return Device::probe(); };
  e.options = {
      {"validation", "", {}, "1: the Khronos validation layer, its messages counted (the tests turn it on)"},
      {"force_staging", "", {}, "1: staging copies even on unified memory"},
      {"max_range_bytes", "", {}, "bytes: lowers maxStorageBufferRange (tests of the bands)"},
      {"k1_direct_max", "K1", {"0", "24"}, "widest w eroded directly, above it van Herk (default 8)"},
      {"k4", "K4", {"plain", "fused"}, "K4 path: fused on GPUs, plain on CPUs"},
      {"loader", "", {}, "path of another libvulkan to open"},
  };
  for (auto& spec : detail::fault_options()) e.options.push_back(std::move(spec));
  e.open = [](const std::string& selector, const detail::OpenOptions& o) -> std::unique_ptr<detail::Backend> {
    Tuning t;
    t.validation = o.flag("validation");
    t.force_staging = o.flag("force_staging");
    t.max_range = static_cast<VkDeviceSize>(o.integer("max_range_bytes", 4096, 1LL << 40, 0));
    t.k1_direct_max = static_cast<int>(o.integer("k1_direct_max", 0, 24, -1));
    t.k4 = o.choice("k4", {"plain", "fused"}, "");
    t.loader = o.text("loader");
    t.faults = detail::FaultPlan(o);
    return std::make_unique<VulkanBackend>(selector, std::move(t));
  };
  return e;
}

}  // namespace daa::vulkan

extern "C" std::size_t daa_vulkan_validation_message_count() { return daa::vulkan::total_validation_messages(); }

extern "C" int daa_vulkan_test_allocate(void* backend, std::size_t bytes) {
  auto& b = dynamic_cast<daa::vulkan::VulkanBackend&>(*static_cast<daa::detail::Backend*>(backend));
  try {
    auto a = b.dev().allocate(bytes);
  } catch (const daa::Error& e) {
    return static_cast<int>(e.category()) + 1;
  }
  return 0;
}
