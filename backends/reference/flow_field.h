// backends/reference/flow_field.h - the float64 fields K4 and K5 of the reference share, and
// K4's sweeps on given derivative images (K5's inner loop is K4's sweep, SPEC K5 step 5).
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include "daa/kernels.h"

namespace daa::reference {

/// A W x H field of doubles; `clamped` reads through the replicate boundary.
struct Field {
  int width = 0;
  int height = 0;
  std::vector<double> values;

  Field() = default;
  Field(int w, int h) : width(w), height(h), values(static_cast<std::size_t>(w) * h, 0.0) {}
  double& at(int x, int y) { return values[static_cast<std::size_t>(y) * width + x]; }
  double at(int x, int y) const { return values[static_cast<std::size_t>(y) * width + x]; }
  double clamped(int x, int y) const { return at(std::clamp(x, 0, width - 1), std::clamp(y, 0, height - 1)); }
};

/// `params.iterations` K4 sweeps of `params.variant` (omega for sor; alpha) on the given
/// Ix, Iy, It, updating u and v in place (horn_schunck.cpp).
void horn_schunck_sweeps(const Field& ix, const Field& iy, const Field& it, Field& u, Field& v,
                         const FlowParams& params);

}  // namespace daa::reference
