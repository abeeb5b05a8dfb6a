// backends/reference/morph.cpp - K1, literally as SPEC.md writes it:
//   O_h(x,y) = max_{|i|<=w} min_{|j|<=w} Ĩ(x+i+j, y), C_h swaps min and max, _v along y;
//   M+ = I - max(O_h, O_v),  M- = min(C_h, C_v) - I.
// Ĩ clamps the summed offset x+i+j: the image is padded once, never the intermediate.
#include <algorithm>
#include <cstdint>

#include "reference.h"

namespace daa::reference {
namespace {

template <class T>
T pixel(ConstImageView in, int x, int y) {
  return in.row<T>(std::clamp(y, 0, in.height - 1))[std::clamp(x, 0, in.width - 1)];
}

// max_i min_j (opening) or min_i max_j (closing) along direction (dx, dy).
template <class T, bool Opening>
T line_filter(ConstImageView in, int x, int y, int dx, int dy, int w) {
  T outer{};
  for (int i = -w; i <= w; ++i) {
    T inner = pixel<T>(in, x + (i - w) * dx, y + (i - w) * dy);
    for (int j = -w; j <= w; ++j) {
      const T v = pixel<T>(in, x + (i + j) * dx, y + (i + j) * dy);
      inner = Opening ? std::min(inner, v) : std::max(inner, v);
    }
    outer = (i == -w) ? inner : (Opening ? std::max(outer, inner) : std::min(outer, inner));
  }
  return outer;
}

template <class T>
void morph_typed(ConstImageView in, ImageView bright, ImageView dark, int w) {
  for (int y = 0; y < in.height; ++y) {
    for (int x = 0; x < in.width; ++x) {
      const T I = in.row<T>(y)[x];
      const T open = std::max(line_filter<T, true>(in, x, y, 1, 0, w), line_filter<T, true>(in, x, y, 0, 1, w));
      const T close = std::min(line_filter<T, false>(in, x, y, 1, 0, w), line_filter<T, false>(in, x, y, 0, 1, w));
      // An opening never exceeds I and a closing is never below it, so both differences
      // are >= 0 and fit the input's type.
      bright.row<T>(y)[x] = static_cast<T>(I - open);
      dark.row<T>(y)[x] = static_cast<T>(close - I);
    }
  }
}

}  // namespace

void morph(ConstImageView in, ImageView bright, ImageView dark, int w) {
  switch (in.type) {
    case PixelType::u8:
      return morph_typed<std::uint8_t>(in, bright, dark, w);
    case PixelType::u16:
      return morph_typed<std::uint16_t>(in, bright, dark, w);
    case PixelType::f32:
      return morph_typed<float>(in, bright, dark, w);
  }
}

}  // namespace daa::reference
