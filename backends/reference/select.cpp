// backends/reference/select.cpp - K2 as SPEC.md writes it: p is a candidate iff mask(p) != 0,
// R(p) > T, and every other p' in the (2q+1)^2 window (inside the image) has R(p') < R(p), or
// R(p') == R(p) with p' after p in raster order. Sorted by R descending, then y, then x.
#include <algorithm>
#include <cstdint>

#include "reference.h"

namespace daa::reference {
namespace {

template <class T>
bool above(T r, const detail::SelectArgs& a) {
  if constexpr (std::is_same_v<T, float>)
    return r > a.threshold_f32;
  else
    return static_cast<std::int64_t>(r) > a.threshold_int;
}

template <class T>
std::vector<detail::RawCandidate> select_typed(ConstImageView R, const ConstImageView* mask,
                                               const detail::SelectArgs& a) {
  std::vector<detail::RawCandidate> out;
  const int q = a.radius;
  for (int y = 0; y < R.height; ++y) {
    for (int x = 0; x < R.width; ++x) {
      if (mask && mask->row<std::uint8_t>(y)[x] == 0) continue;
      const T r = R.row<T>(y)[x];
      if (!above(r, a)) continue;
      bool is_max = true;
      for (int yy = std::max(0, y - q); is_max && yy <= std::min(R.height - 1, y + q); ++yy) {
        for (int xx = std::max(0, x - q); xx <= std::min(R.width - 1, x + q); ++xx) {
          if (xx == x && yy == y) continue;
          const T r2 = R.row<T>(yy)[xx];
          const bool after = yy > y || (yy == y && xx > x);
          if (!(r2 < r || (r2 == r && after))) {
            is_max = false;
            break;
          }
        }
      }
      if (is_max) out.push_back({x, y, static_cast<double>(r)});
    }
  }
  std::sort(out.begin(), out.end(), [](const detail::RawCandidate& l, const detail::RawCandidate& r) {
    if (l.response != r.response) return l.response > r.response;
    if (l.y != r.y) return l.y < r.y;
    return l.x < r.x;
  });
  if (out.size() > static_cast<std::size_t>(a.max_count)) out.resize(a.max_count);
  return out;
}

}  // namespace

std::vector<detail::RawCandidate> select(ConstImageView response, const ConstImageView* mask,
                                         const detail::SelectArgs& args) {
  switch (response.type) {
    case PixelType::u8:
      return select_typed<std::uint8_t>(response, mask, args);
    case PixelType::u16:
      return select_typed<std::uint16_t>(response, mask, args);
    case PixelType::f32:
      return select_typed<float>(response, mask, args);
  }
  return {};
}

}  // namespace daa::reference
