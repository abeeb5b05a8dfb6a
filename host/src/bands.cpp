// host/src/bands.cpp - images larger than a backend's largest kernel buffer
// (Limits::max_window_bytes), for every backend: the backend holds such an image as row bands
// (Buffer::banded()); a kernel never sees bands. The host cuts the frame into core row ranges,
// gathers each core plus its halo into single-buffer windows (Backend::copy_rows), runs the
// backend's kernel on the window and copies the core rows of the result back. At the frame's
// own top and bottom the window edge is the image edge, so the replicate border is the same; at
// a cut, the halo is as wide as the kernel's reach (docs/SPEC.md), so every core pixel reads
// exactly what it reads unbanded and the result is the same bit for bit:
//   K1: 2w rows (the nested window reads I~ at offsets up to +-2w);
//   K2: q rows (the (2q+1)^2 suppression window), all of a window's core candidates kept, the
//       windows' lists merged in SPEC order and cut to n (a window's top-n holds every global
//       top-n candidate of its core, and a row shift keeps the raster tie-break);
//   K3: r rows (the window around each point);
//   K4: k sweeps per round with a halo of k + 1 (Jacobi) or 4k + 1 (four-colour) rows, even so
//       that the colour of a row is the same in the window; the rounds exchange halos through
//       the banded u, v (double-buffered windows so no window reads a neighbour's new rows).
// K5's primitives are banded the same way in bands_pyramid.cpp. Windows are the largest that
// fit one buffer (planned on Backend::row_pitch, the device's padded row), capped at
// kWindowCap over all of a call's windows so the transient memory stays small next to the
// image itself. OpenCL bands above its largest allocation, Vulkan above one descriptor's range.
#include "bands.h"

#include <algorithm>

namespace daa::detail {

// Largest window whose every buffer fits one kernel buffer: `per_row` bytes for each window
// row (the widest buffer), `rows_cap` a further row limit (K2's candidate list). Core rows
// are rounded down to a multiple of `align`; `min_core` is the least core that makes sense
// (K4's double buffering needs core >= halo). The cap on transient memory is shared by the
// call's `buffers` windows.
WindowPlan plan_windows(const Backend& be, const std::string& what, std::size_t per_row, int height, int halo,
                        int align, int min_core, long long rows_cap, const char* cap_what, int buffers) {
  const std::size_t limit = be.limits().max_window_bytes;
  long long rows = static_cast<long long>(limit / per_row);
  const long long capped = static_cast<long long>(kWindowCap / static_cast<std::size_t>(buffers) / per_row);
  // The cap only shrinks windows that still leave most rows for the core.
  if (capped < rows && capped >= 8LL * halo + 8) rows = capped;
  std::string by;
  if (rows_cap >= 0 && rows_cap < rows) {
    rows = rows_cap;
    by = cap_what;
  }
  WindowPlan p;
  p.halo = halo;
  if (rows >= height) {
    p.rows = p.core = height;
    return p;
  }
  long long core = rows - 2LL * halo;
  core -= core % align;
  if (core < min_core)
    throw Error(be.limits().window_error,
                be.name() + ": " + what + " needs windows of at least " + std::to_string(min_core + 2 * halo) +
                    " rows (" + std::to_string(per_row * static_cast<std::size_t>(min_core + 2 * halo)) +
                    " bytes per buffer, halo " + std::to_string(halo) + ") but the device's " +
                    be.limits().window_limit + " of " + std::to_string(limit) + " bytes holds " + std::to_string(rows) +
                    by + " on '" + be.device().name + "'");
  p.core = static_cast<int>(core);
  p.rows = static_cast<int>(core + 2LL * halo);
  return p;
}

std::vector<WindowSpan> window_spans(const WindowPlan& p, int height) {
  std::vector<WindowSpan> out;
  for (int y0 = 0; y0 < height; y0 += p.core) {
    const int y1 = std::min(height, y0 + p.core);
    out.push_back({y0, y1, std::max(0, y0 - p.halo), std::min(height, y1 + p.halo)});
  }
  return out;
}

std::string describe(const char* kernel, const Buffer& b) {
  return std::string(kernel) + " on a " + to_string(b.type) + " " + std::to_string(b.width) + "x" +
         std::to_string(b.height) + " image";
}

namespace {

// A window of `rows` rows; its height is set to each span's before use.
std::unique_ptr<Buffer> window(Backend& be, PixelType type, int width, int rows) {
  return be.allocate(type, width, rows);
}

bool banded(const Buffer* b) { return b && b->banded(); }

}  // namespace

// ---------------------------------------------------------------- K1

void banded_morph(Backend& be, const Buffer& in, Buffer& bright, Buffer& dark, const MorphParams& params) {
  if (!banded(&in) && !banded(&bright) && !banded(&dark)) {
    be.morph(in, bright, dark, params);
    return;
  }
  const WindowPlan p = plan_windows(be, describe("K1", in), be.row_pitch(in.type, in.width), in.height, 2 * params.w);
  auto wi = window(be, in.type, in.width, p.rows), wb = window(be, in.type, in.width, p.rows),
       wd = window(be, in.type, in.width, p.rows);
  for (const WindowSpan& s : window_spans(p, in.height)) {
    wi->height = wb->height = wd->height = s.b1 - s.b0;
    be.copy_rows(in, s.b0, s.b1, *wi, 0);
    be.morph(*wi, *wb, *wd, params);
    be.copy_rows(*wb, s.y0 - s.b0, s.y1 - s.b0, bright, s.y0);
    be.copy_rows(*wd, s.y0 - s.b0, s.y1 - s.b0, dark, s.y0);
  }
  be.finish();  // the windows are released on return
}

// ---------------------------------------------------------------- K2

std::vector<RawCandidate> banded_select(Backend& be, const Buffer& response, const Buffer* mask,
                                        const SelectArgs& args) {
  const int width = response.width, height = response.height, q = args.radius;
  const long long list_rows = be.select_max_rows(width, q);
  if (!banded(&response) && !banded(mask) && list_rows >= height) return be.select(response, mask, args);
  const WindowPlan p = plan_windows(be, describe("K2", response), be.row_pitch(response.type, width), height, q, 1, 1,
                                    list_rows, " (its candidate list is the larger buffer)");
  auto wr = window(be, response.type, width, p.rows);
  std::unique_ptr<Buffer> wm;
  if (mask) wm = window(be, PixelType::u8, width, p.rows);
  SelectArgs all = args;
  all.max_count = 1 << 30;  // every candidate of the window: halo rows are dropped before the cut
  std::vector<RawCandidate> found;
  for (const WindowSpan& s : window_spans(p, height)) {
    wr->height = s.b1 - s.b0;
    be.copy_rows(response, s.b0, s.b1, *wr, 0);
    if (wm) {
      wm->height = s.b1 - s.b0;
      be.copy_rows(*mask, s.b0, s.b1, *wm, 0);
    }
    int kept = 0;
    for (auto c : be.select(*wr, wm.get(), all)) {  // SPEC order within the window
      c.y += s.b0;
      if (c.y < s.y0 || c.y >= s.y1 || kept == args.max_count) continue;
      ++kept;
      found.push_back(c);
    }
  }
  spec_order(found, args.max_count);  // over the frame
  be.release_scratch();               // sized for a window: an unbanded call sizes its own
  return found;
}

// ---------------------------------------------------------------- K3

std::vector<Fit> banded_fit(Backend& be, const Buffer& frame, std::span<const Point> at, const FitTemplates& t,
                            const void* plan) {
  if (!banded(&frame)) return be.fit(frame, at, t, plan);
  const WindowPlan p =
      plan_windows(be, describe("K3", frame), be.row_pitch(frame.type, frame.width), frame.height, t.params.r);
  const std::vector<WindowSpan> sp = window_spans(p, frame.height);
  std::vector<std::vector<std::size_t>> of_span(sp.size());  // point indices per window
  for (std::size_t i = 0; i < at.size(); ++i) of_span[static_cast<std::size_t>(at[i].y / p.core)].push_back(i);
  auto wf = window(be, frame.type, frame.width, p.rows);
  std::vector<Fit> out(at.size());
  for (std::size_t k = 0; k < sp.size(); ++k) {
    if (of_span[k].empty()) continue;
    const WindowSpan& s = sp[k];
    wf->height = s.b1 - s.b0;
    be.copy_rows(frame, s.b0, s.b1, *wf, 0);
    std::vector<Point> local;
    for (std::size_t i : of_span[k]) local.push_back(Point{at[i].x, at[i].y - s.b0});
    std::vector<Fit> fits = be.fit(*wf, local, t, plan);
    for (std::size_t j = 0; j < fits.size(); ++j) {
      fits[j].y += s.b0;
      out[of_span[k][j]] = fits[j];
    }
  }
  return out;
}

// ---------------------------------------------------------------- K4 and K5's sweeps

void flow_rounds(Backend& be, const std::string& what, const std::vector<const Buffer*>& fixed, Buffer& u, Buffer& v,
                 int iterations, bool colour, int extra, const std::function<void(RoundWindow&)>& run) {
  const int width = u.width, height = u.height;
  // Sweeps per round k: as many as keep both halos within half the window, at least 1.
  auto halo_of = [colour](int k) {
    const int h = (colour ? 4 * k : k) + 1;
    return h + (h & 1);  // even: a window's row parity (the colour) equals the frame's
  };
  const std::size_t per_row = be.row_pitch(PixelType::f32, width);  // the widest buffer: f32 flow and derivatives
  const int buffers = static_cast<int>(fixed.size()) + 4 + extra;
  const long long fit_rows =
      static_cast<long long>(std::min(be.limits().max_window_bytes, kWindowCap / buffers) / per_row);
  int k = std::max(1, iterations);
  while (k > 1 && 4LL * halo_of(k) > fit_rows) --k;
  const int halo = halo_of(k);
  const WindowPlan p = plan_windows(be, what, per_row, height, halo, 2, halo, -1, "", buffers);
  const std::vector<WindowSpan> sp = window_spans(p, height);

  std::vector<std::unique_ptr<Buffer>> wf, wx;
  for (const Buffer* b : fixed) wf.push_back(be.allocate(b->type, width, p.rows));
  for (int i = 0; i < extra; ++i) wx.push_back(be.allocate(PixelType::f32, width, p.rows));
  std::unique_ptr<Buffer> wu[2] = {be.allocate(PixelType::f32, width, p.rows),
                                   be.allocate(PixelType::f32, width, p.rows)};
  std::unique_ptr<Buffer> wv[2] = {be.allocate(PixelType::f32, width, p.rows),
                                   be.allocate(PixelType::f32, width, p.rows)};
  std::vector<Buffer*> fixed_w, extra_w;
  for (auto& b : wf) fixed_w.push_back(b.get());
  for (auto& b : wx) extra_w.push_back(b.get());

  auto gather = [&](int slot, const WindowSpan& s) {
    wu[slot]->height = wv[slot]->height = s.b1 - s.b0;
    be.copy_rows(u, s.b0, s.b1, *wu[slot], 0);
    be.copy_rows(v, s.b0, s.b1, *wv[slot], 0);
  };
  // Rounds of k sweeps (the last one shorter); with no sweeps, one round for the outputs.
  for (int done = 0, round = 0; round == 0 || done < iterations; ++round) {
    const int sweeps = std::min(k, iterations - done);
    // Window j computes from slot j % 2; window j + 1 is gathered before window j's core is
    // written back, and reads no core row of window j - 1 (core >= halo), so every window
    // starts from this round's input.
    gather(0, sp[0]);
    for (std::size_t j = 0; j < sp.size(); ++j) {
      const WindowSpan& s = sp[j];
      const int slot = static_cast<int>(j % 2);
      for (std::size_t i = 0; i < fixed.size(); ++i) {
        wf[i]->height = s.b1 - s.b0;
        be.copy_rows(*fixed[i], s.b0, s.b1, *wf[i], 0);
      }
      for (auto& b : wx) b->height = s.b1 - s.b0;
      RoundWindow w{s, p.rows, fixed_w, *wu[slot], *wv[slot], extra_w, sweeps, done + sweeps >= iterations};
      run(w);
      if (j + 1 < sp.size()) gather(1 - slot, sp[j + 1]);
      be.copy_rows(*wu[slot], s.y0 - s.b0, s.y1 - s.b0, u, s.y0);
      be.copy_rows(*wv[slot], s.y0 - s.b0, s.y1 - s.b0, v, s.y0);
    }
    done += sweeps;
  }
  be.finish();  // the windows are released on return
}

void banded_horn_schunck(Backend& be, const Buffer& i1, const Buffer& i2, Buffer& u, Buffer& v, const FlowArgs& args) {
  if (!banded(&i1) && !banded(&i2) && !banded(&u) && !banded(&v) && !banded(args.magnitude) && !banded(args.mask)) {
    be.horn_schunck(i1, i2, u, v, args);
    return;
  }
  // The outputs come from the last round's windows.
  std::unique_ptr<Buffer> wmag, wmask;
  flow_rounds(be, describe("K4", i1), {&i1, &i2}, u, v, args.params.iterations,
              args.params.variant != FlowVariant::jacobi, 0, [&](RoundWindow& w) {
                FlowArgs a = args;
                a.params.iterations = w.sweeps;
                a.magnitude = a.mask = nullptr;
                if (w.last && args.magnitude) {
                  if (!wmag) wmag = be.allocate(PixelType::f32, u.width, w.capacity);
                  (a.magnitude = wmag.get())->height = w.u.height;
                }
                if (w.last && args.mask) {
                  if (!wmask) wmask = be.allocate(PixelType::u8, u.width, w.capacity);
                  (a.mask = wmask.get())->height = w.u.height;
                }
                be.horn_schunck(*w.fixed[0], *w.fixed[1], w.u, w.v, a);
                const int c0 = w.span.y0 - w.span.b0, c1 = w.span.y1 - w.span.b0;
                if (a.magnitude) be.copy_rows(*wmag, c0, c1, *args.magnitude, w.span.y0);
                if (a.mask) be.copy_rows(*wmask, c0, c1, *args.mask, w.span.y0);
              });
}

}  // namespace daa::detail
