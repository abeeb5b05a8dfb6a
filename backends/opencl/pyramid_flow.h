// backends/opencl/pyramid_flow.h - K5's device primitives on OpenCL
// (kernels/pyramid_flow/pyramid_flow.cl; the sweeps are K4's hs_jacobi / hs_colour).
#pragma once

#include <span>
#include <utility>
#include <vector>

#include "backends/opencl/launchers.h"

namespace daa::opencl {

/// kernels/pyramid_flow/pyramid_flow.cl, embedded by backends/opencl/CMakeLists.txt.
extern const EmbeddedSource kPyramidFlowSource;

/// Small device state kept between calls: the blur weights last uploaded (per sigma) and the
/// range reduction's per-group partials. Sized once; nothing grows over a stream.
struct PyramidScratch {
  std::vector<std::vector<double>> weight_keys;
  std::vector<DeviceMemory> weights;
  DeviceMemory partials;
};

class PyramidLauncher {
 public:
  PyramidLauncher(Runtime& rt, detail::MemoryCounter& memory) : rt_(rt), memory_(memory) {}
  std::pair<double, double> range(const ClBuffer& i1, const ClBuffer& i2);
  void normalise(const ClBuffer& in, ClBuffer& out, double lo, double hi);
  void blur(const ClBuffer& in, ClBuffer& tmp, ClBuffer& out, std::span<const double> weights);
  void reduce(const ClBuffer& in, ClBuffer& out);
  void prolong(const ClBuffer& coarse, ClBuffer& fine);
  void gradient(const ClBuffer& b, ClBuffer& bx, ClBuffer& by);
  void warp(const ClBuffer& a, const ClBuffer& b, const ClBuffer& bx, const ClBuffer& by, const ClBuffer& u,
            const ClBuffer& v, ClBuffer& ix, ClBuffer& iy, ClBuffer& it);
  void sweeps(const ClBuffer& ix, const ClBuffer& iy, const ClBuffer& it, ClBuffer& u, ClBuffer& v, ClBuffer* next_u,
              ClBuffer* next_v, const FlowParams& p);
  void magnitude(const ClBuffer& u, const ClBuffer& v, ClBuffer* magnitude, ClBuffer* mask, double tau);

 private:
  const DeviceMemory& weights_for(std::span<const double> weights);
  void launch2(cl_kernel k, int w, int h, const char* what);
  Runtime& rt_;
  detail::MemoryCounter& memory_;
  PyramidScratch scratch_;
};

}  // namespace daa::opencl
