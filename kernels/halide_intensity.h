// kernels/halide_intensity.h - SPEC's f(I) for the Halide generators of K4 and K5: the
// frame's pixel as float32 in [0, 1] (u8 / 255, u16 / 65535, f32 as it is).
#pragma once

#include "Halide.h"

namespace daa_hl {

inline Halide::Expr intensity(const Halide::Expr& v) {
  const Halide::Type t = v.type();
  if (t.is_float()) return v;
  return Halide::cast<float>(v) / (t.bits() == 8 ? 255.0f : 65535.0f);  // f(I) = I / 255 or I / 65535
}

}  // namespace daa_hl
