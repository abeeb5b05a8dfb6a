// backends/opencl/select.cpp - K2 launcher: kernels/select/select.cl.
#include <algorithm>
#include <cstring>

#include "backends/opencl/launchers.h"

namespace daa::opencl {

namespace {
// A work-item's columns and rows (select.cl's LANES, BLOCK_ROWS).
constexpr std::size_t kSelectLanes = 16;
constexpr std::size_t kSelectBlockRows = 64;
// Candidates are pairwise more than q apart (Chebyshev), so this many slots always suffice.
std::size_t list_capacity(int width, int height, int q) {
  return static_cast<std::size_t>((width + q) / (q + 1)) * ((height + q) / (q + 1));
}
}  // namespace

void reserve_select_scratch(Runtime& rt, int width, int rows, int q, SelectScratch& scratch,
                            detail::MemoryCounter& memory) {
  const std::size_t capacity = list_capacity(width, rows, q);
  if (!scratch.count.get())
    scratch.count = DeviceMemory(rt.context(), sizeof(cl_uint), memory, CL_MEM_READ_WRITE, &rt.faults());
  if (scratch.list.bytes() < capacity * sizeof(cl_uint2)) {
    scratch.list.reset();
    scratch.list = rt.image_memory(capacity * sizeof(cl_uint2), memory, "the K2 candidate list");
  }
}

std::vector<detail::RawCandidate> launch_select(Runtime& rt, const ClBuffer& response, const ClBuffer* mask,
                                                const detail::SelectArgs& args, SelectScratch& scratch,
                                                detail::MemoryCounter& memory) {
  const int width = response.width, height = response.height, q = args.radius;
  const std::size_t capacity = list_capacity(width, height, q);
  reserve_select_scratch(rt, width, height, q, scratch, memory);
  // A fill takes its pattern at once: a non-blocking write would read `zero` after a later
  // failure (a launch error) had thrown out of this frame.
  const cl_uint zero = 0;
  check(rt.transfer([&] {
    return clEnqueueFillBuffer(rt.queue(), scratch.count.get(), &zero, sizeof(zero), 0, sizeof(zero), 0, nullptr,
                               nullptr);
  }),
        "clEnqueueFillBuffer(count)");

  cl_kernel k = rt.kernel(kSelectSource, pixel_options(response.type), "select_candidates");
  const cl_int has_mask = mask ? 1 : 0;
  const cl_mem mask_mem = mask ? mask->mem.get() : nullptr;
  const cl_uint cap = static_cast<cl_uint>(capacity);
  const cl_int q_arg = q;
  if (response.type == PixelType::f32) {
    Runtime::set_args(k, response.mem, mask_mem, has_mask, width, height, args.threshold_f32, q_arg, scratch.count,
                      scratch.list, cap);
  } else {
    // Integer maps hold 0..65535: clamping T to [-1, 65535] keeps R > T unchanged.
    const cl_int t = static_cast<cl_int>(std::clamp<std::int64_t>(args.threshold_int, -1, 65535));
    Runtime::set_args(k, response.mem, mask_mem, has_mask, width, height, t, q_arg, scratch.count, scratch.list, cap);
  }
  std::size_t lx = 1;
  const std::size_t wg = std::min<std::size_t>({rt.kernel_work_group(k), rt.device().max_item[0], 64});
  const std::size_t runs = (static_cast<std::size_t>(width) + kSelectLanes - 1) / kSelectLanes;
  while (lx * 2 <= wg && lx < runs) lx *= 2;
  const std::size_t global[2] = {runs, (static_cast<std::size_t>(height) + kSelectBlockRows - 1) / kSelectBlockRows};
  const std::size_t local[2] = {lx, 1};
  rt.launch(k, 2, global, local, "select_candidates");

  cl_uint n = 0;
  check(rt.transfer([&] {
    return clEnqueueReadBuffer(rt.queue(), scratch.count.get(), CL_TRUE, 0, sizeof(n), &n, 0, nullptr, nullptr);
  }),
        "clEnqueueReadBuffer(count)");
  if (n > capacity)
    throw Error(ErrorCategory::device, "opencl: select found " + std::to_string(n) + " candidates, more than the " +
                                           std::to_string(capacity) + " the suppression radius allows");
  std::vector<cl_uint2> raw(n);
  if (n)
    check(rt.transfer([&] {
      return clEnqueueReadBuffer(rt.queue(), scratch.list.get(), CL_TRUE, 0, n * sizeof(cl_uint2), raw.data(), 0,
                                 nullptr, nullptr);
    }),
          "clEnqueueReadBuffer(candidates)");

  const bool is_float = response.type == PixelType::f32;
  std::vector<detail::RawCandidate> out(n);
  for (cl_uint i = 0; i < n; ++i) {
    float f = 0.0f;
    std::memcpy(&f, &raw[i].s[1], sizeof f);
    out[i] = {static_cast<int>(raw[i].s[0] % static_cast<cl_uint>(width)),
              static_cast<int>(raw[i].s[0] / static_cast<cl_uint>(width)),
              is_float ? static_cast<double>(f) : static_cast<double>(raw[i].s[1])};
  }
  detail::spec_order(out, args.max_count);
  return out;
}

}  // namespace daa::opencl
