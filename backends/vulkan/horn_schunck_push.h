// backends/vulkan/horn_schunck_push.h - the push-constant blocks of K4's sweep and finish
// shaders (kernels/horn_schunck/*.comp), shared by K4 (horn_schunck.cpp) and K5's sweeps
// (pyramid_flow.cpp). Layouts must match the shaders' push blocks byte for byte.
#pragma once

#include <cstdint>

namespace daa::vulkan {

struct StepPush {  // horn_schunck.comp: one colour step
  std::int32_t width, height, stride, colour;
  float alpha2, omega;
};
struct JacobiPush {  // horn_schunck_jacobi.comp: one Jacobi sweep
  std::int32_t width, height, stride;
  float alpha2;
};
struct FinishPush {  // horn_schunck_finish.comp: |w|^2 and the mask
  std::int32_t width, height, stride;
  std::uint32_t flags;
  float tau;
};
static_assert(sizeof(StepPush) == 24 && sizeof(JacobiPush) == 16 && sizeof(FinishPush) == 20);

constexpr std::uint32_t kSweepRun = 16;   // RUN in horn_schunck.comp, horn_schunck_jacobi.comp, _derivatives.comp
constexpr std::uint32_t kJacobiRows = 4;  // ROWS in horn_schunck_jacobi.comp

}  // namespace daa::vulkan
