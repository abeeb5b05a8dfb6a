// host/src/bands_pyramid.cpp - K5's primitives on images a backend holds as row bands, the
// way bands.cpp runs K1-K4: windows of rows gathered with copy_rows, the backend's own
// primitive on each, the core rows copied back. The halos (docs/SPEC.md K5):
//   range, normalise, |w|^2: none (per pixel; the range combines the windows' min and max);
//   blur: the ceil(3 sigma) taps of the column pass; gradient: 1 row;
//   reduce: none, with windows of whole row pairs (even starts, even heights but at the end);
//   prolong: 2 fine rows, windows starting on even rows (fine row y samples coarse row
//     (y - 1/2) / 2, so an even start keeps every sample's fraction);
//   warp: the reach of the window's own flow, floor(min v) - 1 to floor(max v) + 2 rows (the
//     bicubic's taps), read from the window's v with the backend's range primitive;
//   sweeps: K4's rounds (bands.cpp, flow_rounds).
// Every primitive but the warp gives the unbanded result bit for bit. The warp samples B at
// y + v in window coordinates, y - b0 + v: the same point, rounded at a smaller magnitude (an
// f32 ulp of y + v, ~2^-12 px at y = 4096, is the most it moves), so a banded K5 differs from
// an unbanded one by float32 rounding, as two backends do (tests/test_pyramid_flow.cpp).
#include <algorithm>
#include <cmath>

#include "bands.h"

namespace daa::detail {
namespace {

using Windows = std::vector<std::unique_ptr<Buffer>>;

bool any_banded(std::initializer_list<const Buffer*> images) {
  return std::any_of(images.begin(), images.end(), [](const Buffer* b) { return b && b->banded(); });
}

// Windows of `rows` rows like each image (its type and width; none for a null image).
Windows windows_like(Backend& be, const std::vector<const Buffer*>& images, int rows) {
  Windows out;
  for (const Buffer* b : images) out.push_back(b ? be.allocate(b->type, b->width, rows) : nullptr);
  return out;
}

void gather(Backend& be, const std::vector<const Buffer*>& images, Windows& w, int b0, int b1) {
  for (std::size_t i = 0; i < images.size(); ++i)
    if (images[i]) {
      w[i]->height = b1 - b0;
      be.copy_rows(*images[i], b0, b1, *w[i], 0);
    }
}

void scatter(Backend& be, Windows& w, const std::vector<Buffer*>& images, const WindowSpan& s) {
  for (std::size_t i = 0; i < images.size(); ++i)
    if (images[i]) be.copy_rows(*w[i], s.y0 - s.b0, s.y1 - s.b0, *images[i], s.y0);
}

Buffer* raw(const std::unique_ptr<Buffer>& b) { return b.get(); }

// Inputs and outputs of one size on windows with `halo` rows each side; `run(in, out)` on
// each window. An output may be an input (the blur runs in place): window j + 1's inputs are
// gathered before window j's core is written back, and reach no core row of window j - 1
// (core >= halo), so every window reads the call's input.
template <class Run>
void same_size(Backend& be, const char* kernel, int halo, const std::vector<const Buffer*>& in,
               const std::vector<Buffer*>& out, int scratch, Run run) {
  const Buffer& first = *in[0];
  const int height = first.height;
  const int buffers = static_cast<int>(2 * in.size() + out.size()) + scratch;
  const WindowPlan p = plan_windows(be, describe(kernel, first), be.row_pitch(PixelType::f32, first.width), height,
                                    halo, 1, std::max(1, halo), -1, "", buffers);
  std::vector<const Buffer*> out_like(out.begin(), out.end());
  Windows wi[2] = {windows_like(be, in, p.rows), windows_like(be, in, p.rows)};
  Windows wo = windows_like(be, out_like, p.rows), ws;
  for (int i = 0; i < scratch; ++i) ws.push_back(be.allocate(PixelType::f32, first.width, p.rows));
  const std::vector<WindowSpan> sp = window_spans(p, height);
  gather(be, in, wi[0], sp[0].b0, sp[0].b1);
  for (std::size_t j = 0; j < sp.size(); ++j) {
    const WindowSpan& s = sp[j];
    Windows& cur = wi[j % 2];
    for (auto& b : wo)
      if (b) b->height = s.b1 - s.b0;
    for (auto& b : ws) b->height = s.b1 - s.b0;
    run(cur, wo, ws);
    if (j + 1 < sp.size()) gather(be, in, wi[(j + 1) % 2], sp[j + 1].b0, sp[j + 1].b1);
    scatter(be, wo, out, s);
  }
  be.finish();  // the windows are released on return
}

}  // namespace

std::pair<double, double> banded_pyramid_range(Backend& be, const Buffer& i1, const Buffer& i2) {
  if (!any_banded({&i1, &i2})) return be.pyramid_range(i1, i2);
  const WindowPlan p =
      plan_windows(be, describe("K5 range", i1), be.row_pitch(i1.type, i1.width), i1.height, 0, 1, 1, -1, "", 2);
  Windows w = windows_like(be, {&i1, &i2}, p.rows);
  double lo = INFINITY, hi = -INFINITY;
  for (const WindowSpan& s : window_spans(p, i1.height)) {
    gather(be, {&i1, &i2}, w, s.b0, s.b1);
    const auto [l, h] = be.pyramid_range(*w[0], *w[1]);
    lo = std::min(lo, l);
    hi = std::max(hi, h);
  }
  return {lo, hi};
}

void banded_pyramid_normalise(Backend& be, const Buffer& in, Buffer& out, double lo, double hi) {
  if (!any_banded({&in, &out})) return be.pyramid_normalise(in, out, lo, hi);
  same_size(be, "K5 normalise", 0, {&in}, {&out}, 0,
            [&](Windows& i, Windows& o, Windows&) { be.pyramid_normalise(*i[0], *o[0], lo, hi); });
}

void banded_pyramid_blur(Backend& be, const Buffer& in, Buffer& tmp, Buffer& out, std::span<const double> weights) {
  if (!any_banded({&in, &tmp, &out})) return be.pyramid_blur(in, tmp, out, weights);
  const int radius = static_cast<int>(weights.size() / 2);
  same_size(be, "K5 blur", radius, {&in}, {&out}, 1,
            [&](Windows& i, Windows& o, Windows& s) { be.pyramid_blur(*i[0], *s[0], *o[0], weights); });
}

void banded_pyramid_gradient(Backend& be, const Buffer& b, Buffer& bx, Buffer& by) {
  if (!any_banded({&b, &bx, &by})) return be.pyramid_gradient(b, bx, by);
  same_size(be, "K5 gradient", 1, {&b}, {&bx, &by}, 0,
            [&](Windows& i, Windows& o, Windows&) { be.pyramid_gradient(*i[0], *o[0], *o[1]); });
}

void banded_pyramid_magnitude(Backend& be, const Buffer& u, const Buffer& v, Buffer* magnitude, Buffer* mask,
                              double tau) {
  if (!any_banded({&u, &v, magnitude, mask})) return be.pyramid_magnitude(u, v, magnitude, mask, tau);
  same_size(be, "K5 |w|^2", 0, {&u, &v}, {magnitude, mask}, 0,
            [&](Windows& i, Windows& o, Windows&) { be.pyramid_magnitude(*i[0], *i[1], raw(o[0]), raw(o[1]), tau); });
}

void banded_pyramid_reduce(Backend& be, const Buffer& in, Buffer& out) {
  if (!any_banded({&in, &out})) return be.pyramid_reduce(in, out);
  // Planned on the coarse rows; a fine window holds two rows for each.
  const WindowPlan p = plan_windows(be, describe("K5 reduce", in), 2 * be.row_pitch(PixelType::f32, in.width),
                                    out.height, 0, 1, 1, -1, "", 2);
  auto wf = be.allocate(PixelType::f32, in.width, std::min(in.height, 2 * p.rows));
  auto wc = be.allocate(PixelType::f32, out.width, p.rows);
  for (const WindowSpan& s : window_spans(p, out.height)) {
    const int f0 = 2 * s.y0, f1 = std::min(in.height, 2 * s.y1);
    wf->height = f1 - f0;
    be.copy_rows(in, f0, f1, *wf, 0);
    wc->height = s.y1 - s.y0;
    be.pyramid_reduce(*wf, *wc);
    be.copy_rows(*wc, 0, s.y1 - s.y0, out, s.y0);
  }
  be.finish();
}

void banded_pyramid_prolong(Backend& be, const Buffer& coarse, Buffer& fine) {
  if (!any_banded({&coarse, &fine})) return be.pyramid_prolong(coarse, fine);
  const WindowPlan p = plan_windows(be, describe("K5 prolong", fine), be.row_pitch(PixelType::f32, fine.width),
                                    fine.height, 2, 2, 1, -1, "", 2);
  auto wf = be.allocate(PixelType::f32, fine.width, p.rows);
  auto wc = be.allocate(PixelType::f32, coarse.width, std::min(coarse.height, p.rows / 2 + 1));
  for (const WindowSpan& s : window_spans(p, fine.height)) {
    // b0 is even (cores are, the halo is 2): the window's coarse rows start at b0 / 2.
    const int c0 = s.b0 / 2, c1 = std::min(coarse.height, (s.b1 + 1) / 2);
    wc->height = c1 - c0;
    be.copy_rows(coarse, c0, c1, *wc, 0);
    wf->height = s.b1 - s.b0;
    be.pyramid_prolong(*wc, *wf);
    be.copy_rows(*wf, s.y0 - s.b0, s.y1 - s.b0, fine, s.y0);
  }
  be.finish();
}

void banded_pyramid_warp(Backend& be, const Buffer& a, const Buffer& b, const Buffer& bx, const Buffer& by,
                         const Buffer& u, const Buffer& v, Buffer& ix, Buffer& iy, Buffer& it) {
  if (!any_banded({&a, &b, &bx, &by, &u, &v, &ix, &iy, &it})) return be.pyramid_warp(a, b, bx, by, u, v, ix, iy, it);
  const int height = a.height;
  const std::vector<const Buffer*> in = {&a, &b, &bx, &by, &u, &v};
  const std::vector<Buffer*> out = {&ix, &iy, &it};
  // Windows as large as fit; cores start at half of that, leaving the rest for the flow's reach,
  // and are halved where a core's reach needs more.
  const WindowPlan p =
      plan_windows(be, describe("K5 warp", a), be.row_pitch(PixelType::f32, a.width), height, 0, 1, 1, -1, "", 10);
  const std::vector<const Buffer*> out_like(out.begin(), out.end());
  Windows wi = windows_like(be, in, p.rows), wo = windows_like(be, out_like, p.rows);
  auto wv = be.allocate(PixelType::f32, v.width, p.rows);
  // Rows [y0, y1)'s reach: where their bicubic taps can fall (clamped to the image).
  auto reach = [&](int y0, int y1) {
    wv->height = y1 - y0;
    be.copy_rows(v, y0, y1, *wv, 0);
    auto [lo, hi] = be.pyramid_range(*wv, *wv);
    const double limit = height;  // beyond the image every tap is a border row
    lo = std::isnan(lo) ? 0.0 : std::clamp(lo, -limit, limit);
    hi = std::isnan(hi) ? 0.0 : std::clamp(hi, -limit, limit);
    const int b0 = std::clamp(y0 + static_cast<int>(std::floor(lo)) - 1, 0, y0);
    const int b1 = std::clamp(y1 - 1 + static_cast<int>(std::floor(hi)) + 3, y1, height);
    return std::pair{b0, b1};
  };
  const int core = p.rows == height ? height : std::max(1, p.rows / 2);
  for (int y0 = 0; y0 < height;) {
    int y1 = std::min(height, y0 + core);
    auto [b0, b1] = reach(y0, y1);
    while (b1 - b0 > p.rows && y1 - y0 > 1) {
      y1 = y0 + (y1 - y0) / 2;
      std::tie(b0, b1) = reach(y0, y1);
    }
    if (b1 - b0 > p.rows)
      throw Error(be.limits().window_error, be.name() + ": " + describe("K5 warp", a) + " at row " +
                                                std::to_string(y0) + ": the flow reaches rows " + std::to_string(b0) +
                                                " to " + std::to_string(b1 - 1) + ", more than the " +
                                                std::to_string(p.rows) + " rows a window of the device's " +
                                                be.limits().window_limit + " of " +
                                                std::to_string(be.limits().max_window_bytes) + " bytes holds");
    gather(be, in, wi, b0, b1);
    for (auto& w : wo) w->height = b1 - b0;
    be.pyramid_warp(*wi[0], *wi[1], *wi[2], *wi[3], *wi[4], *wi[5], *wo[0], *wo[1], *wo[2]);
    scatter(be, wo, out, WindowSpan{y0, y1, b0, b1});
    y0 = y1;
  }
  be.finish();
}

void banded_pyramid_sweeps(Backend& be, const Buffer& ix, const Buffer& iy, const Buffer& it, Buffer& u, Buffer& v,
                           Buffer* next_u, Buffer* next_v, const FlowParams& params) {
  if (!any_banded({&ix, &iy, &it, &u, &v, next_u, next_v}))
    return be.pyramid_sweeps(ix, iy, it, u, v, next_u, next_v, params);
  const bool jacobi = params.variant == FlowVariant::jacobi;
  flow_rounds(be, describe("K5 sweeps", u), {&ix, &iy, &it}, u, v, params.iterations, !jacobi, jacobi ? 2 : 0,
              [&](RoundWindow& w) {
                FlowParams p = params;
                p.iterations = w.sweeps;
                be.pyramid_sweeps(*w.fixed[0], *w.fixed[1], *w.fixed[2], w.u, w.v, jacobi ? w.extra[0] : nullptr,
                                  jacobi ? w.extra[1] : nullptr, p);
              });
}

}  // namespace daa::detail
