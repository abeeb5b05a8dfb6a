// host/src/pyramid_flow.h - K5's orchestration (SPEC K5), written once for every backend on
// the backend's K5 primitives (backends/backend.h).
#pragma once

#include <memory>
#include <vector>

#include "../../backends/backend.h"
#include "daa/image.h"
#include "daa/kernels.h"

namespace daa::detail {

/// One pyramid level's device buffers (all f32, the level's size). Level 0 has no u, v: the
/// flow there goes straight into the caller's result images.
struct PyramidLevel {
  int width = 0;
  int height = 0;
  std::unique_ptr<Buffer> a, b, bx, by, ix, iy, it;
  std::unique_ptr<Buffer> u, v;            ///< levels >= 1
  std::unique_ptr<Buffer> next_u, next_v;  ///< jacobi only
};

/// What a PyramidFlowPlan holds: everything a call needs except the result images.
struct PyramidFlowState {
  PixelType type = PixelType::u8;
  int width = 0;
  int height = 0;
  PyramidFlowParams params;
  std::vector<PyramidLevel> levels;
  std::vector<double> presmooth_weights;  ///< SPEC K5 step 2 with sigma0 (empty: none)
  std::vector<double> level_weights;      ///< SPEC K5 step 2 with sigma = 1
  HostImage zero_coarse;                  ///< the coarsest level's initial flow
  std::size_t bytes = 0;
};

/// SPEC K5 step 2: the normalised Gaussian weights of sigma.
std::vector<double> gaussian_weights(double sigma);

/// Allocates a plan's buffers on `backend` (parameters already valid).
std::unique_ptr<PyramidFlowState> make_pyramid_flow_state(Backend& backend, PixelType type, int width, int height,
                                                          const PyramidFlowParams& params);

/// K5 from i1 to i2 into u, v (f32, the frames' size); magnitude and mask when not null.
void run_pyramid_flow(Backend& backend, PyramidFlowState& state, const Buffer& i1, const Buffer& i2, Buffer& u,
                      Buffer& v, Buffer* magnitude, Buffer* mask);

}  // namespace daa::detail
