// host/src/bands.h - every kernel on images a backend holds as row bands (bands.cpp): the
// Context calls these, which call the backend directly when nothing is banded.
#pragma once

#include <functional>
#include <span>
#include <string>
#include <vector>

#include "../../backends/backend.h"

namespace daa::detail {

/// Transient windows of one banded call stay below this many bytes in all (where the
/// device's window limit allows fewer rows, that limit decides).
inline constexpr std::size_t kWindowCap = std::size_t{64} << 20;

/// A banded call's windows: `rows` rows each (core + both halos, <= the image height).
struct WindowPlan {
  int rows = 0;
  int core = 0;
  int halo = 0;
};
/// One window: core rows [y0, y1) inside rows [b0, b1) of the image.
struct WindowSpan {
  int y0, y1, b0, b1;
};
/// The largest windows of `buffers` buffers of `per_row` bytes a row that fit the backend's
/// window limit (and kWindowCap); cores a multiple of `align`, at least `min_core` rows, at
/// most `rows_cap` rows a window where >= 0 (named by `cap_what` in the error). Throws the
/// limit's window_error naming the sizes when no window fits.
WindowPlan plan_windows(const Backend& be, const std::string& what, std::size_t per_row, int height, int halo,
                        int align = 1, int min_core = 1, long long rows_cap = -1, const char* cap_what = "",
                        int buffers = 1);
std::vector<WindowSpan> window_spans(const WindowPlan& p, int height);
/// "K1 on a u8 301x419 image", for errors.
std::string describe(const char* kernel, const Buffer& b);

/// One window of a round of sweeps (flow_rounds).
struct RoundWindow {
  const WindowSpan& span;
  int capacity;                 // rows every window buffer holds
  std::vector<Buffer*>& fixed;  // the read-only images' windows, in the order given
  Buffer& u;
  Buffer& v;
  std::vector<Buffer*>& extra;  // f32 scratch windows
  int sweeps;                   // sweeps this round
  bool last;                    // the last round
};
/// K4's sweeps on banded u, v: rounds of k sweeps on windows whose halo (k + 1 Jacobi,
/// 4k + 1 four-colour, even) covers what k sweeps propagate, u and v double-buffered so that
/// every window starts from the round's input. `run` sweeps one window in place.
void flow_rounds(Backend& be, const std::string& what, const std::vector<const Buffer*>& fixed, Buffer& u, Buffer& v,
                 int iterations, bool colour, int extra, const std::function<void(RoundWindow&)>& run);

void banded_morph(Backend& be, const Buffer& in, Buffer& bright, Buffer& dark, const MorphParams& params);
std::vector<RawCandidate> banded_select(Backend& be, const Buffer& response, const Buffer* mask,
                                        const SelectArgs& args);
std::vector<Fit> banded_fit(Backend& be, const Buffer& frame, std::span<const Point> at, const FitTemplates& t,
                            const void* plan);
void banded_horn_schunck(Backend& be, const Buffer& i1, const Buffer& i2, Buffer& u, Buffer& v, const FlowArgs& args);

// K5's primitives (bands_pyramid.cpp): the backend's own call when nothing is banded.
std::pair<double, double> banded_pyramid_range(Backend& be, const Buffer& i1, const Buffer& i2);
void banded_pyramid_normalise(Backend& be, const Buffer& in, Buffer& out, double lo, double hi);
void banded_pyramid_blur(Backend& be, const Buffer& in, Buffer& tmp, Buffer& out, std::span<const double> weights);
void banded_pyramid_reduce(Backend& be, const Buffer& in, Buffer& out);
void banded_pyramid_prolong(Backend& be, const Buffer& coarse, Buffer& fine);
void banded_pyramid_gradient(Backend& be, const Buffer& b, Buffer& bx, Buffer& by);
void banded_pyramid_warp(Backend& be, const Buffer& a, const Buffer& b, const Buffer& bx, const Buffer& by,
                         const Buffer& u, const Buffer& v, Buffer& ix, Buffer& iy, Buffer& it);
void banded_pyramid_sweeps(Backend& be, const Buffer& ix, const Buffer& iy, const Buffer& it, Buffer& u, Buffer& v,
                           Buffer* next_u, Buffer* next_v, const FlowParams& params);
void banded_pyramid_magnitude(Backend& be, const Buffer& u, const Buffer& v, Buffer* magnitude, Buffer* mask,
                              double tau);

}  // namespace daa::detail
