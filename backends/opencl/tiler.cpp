// backends/opencl/tiler.cpp - the host tiler: images larger than the device's largest
// allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE, or the max_alloc_bytes option).
//
// Such an image is held on the device as row bands, each its own cl_mem (ClBuffer::bands).
// A kernel never sees bands: the tiler cuts the frame into core row ranges, gathers each
// core plus a halo into single-buffer windows (device-to-device copies), runs the ordinary
// launcher on the window and copies the core rows of the result back. At the frame's own top
// and bottom the window edge is the image edge, so the replicate border is the same; at a cut,
// the halo is as wide as the kernel's reach, so every core pixel reads exactly what it reads
// untiled and the result is the same bit for bit:
//   K1: 2w rows (SPEC: the nested window reads I~ at offsets up to +-2w);
//   K2: q rows (the (2q+1)^2 suppression window), all of a window's core candidates kept, the
//       bands' lists merged in SPEC order and cut to n (a band's top-n holds every global
//       top-n candidate of that band, and a row shift keeps the raster tie-break);
//   K3: r rows (the window around each point);
//   K4: k sweeps per round with a halo of k + 1 (Jacobi) or 4k + 1 (four-colour) rows, even so
//       that the colour of a row is the same in the window; the rounds exchange halos through
//       the banded u, v (double-buffered windows so no band reads a neighbour's new rows).
// Windows are the largest that fit one allocation, capped at kWindowCap so the transient
// memory stays small next to the image itself.
#include <algorithm>
#include <cstring>

#include "backends/opencl/launchers.h"

namespace daa::opencl {
namespace {

constexpr std::size_t kWindowCap = std::size_t{64} << 20;

std::size_t row_bytes(PixelType type, int width) { return pixel_size(type) * static_cast<std::size_t>(width); }

std::string describe(const char* kernel, PixelType type, int width, int height) {
  return std::string(kernel) + " on a " + to_string(type) + " " + std::to_string(width) + "x" + std::to_string(height) +
         " image";
}

// The core row ranges of a tiled call and the window size they need.
struct Plan {
  int rows = 0;  // window rows (core + both halos), <= height
  int core = 0;  // core rows per window
  int halo = 0;
};

// Largest window whose every buffer fits one allocation: `per_row` bytes for each window
// row (the widest buffer), `extra_rows_cap` a further row limit (e.g. K2's candidate list).
// Core rows are rounded down to a multiple of `align`; `min_core` is the least core that
// makes sense (K4's double buffering needs core >= halo).
Plan plan_windows(const Runtime& rt, const std::string& what, std::size_t per_row, int height, int halo, int align = 1,
                  int min_core = 1, long long extra_rows_cap = -1, const char* extra_what = "") {
  const std::size_t limit = rt.max_alloc();
  long long rows = static_cast<long long>(limit / per_row);
  const long long capped = static_cast<long long>(kWindowCap / per_row);
  // The cap only shrinks windows that still leave most rows for the core.
  if (capped < rows && capped >= 8LL * halo + 8) rows = capped;
  std::string by = "";
  if (extra_rows_cap >= 0 && extra_rows_cap < rows) {
    rows = extra_rows_cap;
    by = extra_what;
  }
  Plan p;
  p.halo = halo;
  if (rows >= height) {
    p.rows = p.core = height;
    return p;
  }
  long long core = rows - 2LL * halo;
  core -= core % align;
  if (core < min_core)
    throw Error(ErrorCategory::out_of_memory,
                "opencl: " + what + " needs windows of at least " + std::to_string(min_core + 2 * halo) + " rows (" +
                    std::to_string(per_row * static_cast<std::size_t>(min_core + 2 * halo)) +
                    " bytes per buffer, halo " + std::to_string(halo) + ") but the device's largest allocation of " +
                    std::to_string(limit) + " bytes holds " + std::to_string(rows) + by + " on '" + rt.device().name +
                    "'");
  p.core = static_cast<int>(core);
  p.rows = static_cast<int>(core + 2LL * halo);
  return p;
}

// One window: core rows [y0, y1) inside rows [b0, b1) of the frame.
struct Span {
  int y0, y1, b0, b1;
};
std::vector<Span> spans(const Plan& p, int height) {
  std::vector<Span> out;
  for (int y0 = 0; y0 < height; y0 += p.core) {
    const int y1 = std::min(height, y0 + p.core);
    out.push_back({y0, y1, std::max(0, y0 - p.halo), std::min(height, y1 + p.halo)});
  }
  return out;
}

std::unique_ptr<ClBuffer> window(Runtime& rt, PixelType type, int width, int rows, detail::MemoryCounter& memory) {
  auto b = std::make_unique<ClBuffer>();
  b->type = type;
  b->width = width;
  b->height = rows;
  b->mem = rt.image_memory(b->bytes(), memory, "a tiler window");
  return b;
}

// The buffer and row holding row y of b, and how many rows follow it there.
struct Where {
  cl_mem mem;
  int row;
  int rows;
};
Where locate(const ClBuffer& b, int y) {
  if (!b.banded()) return {b.mem.get(), y, b.height - y};
  const int k = y / b.band_rows, r = y % b.band_rows;
  return {b.bands[static_cast<std::size_t>(k)].get(), r, std::min(b.band_rows, b.height - k * b.band_rows) - r};
}

// Rows of a host view <-> an image, band by band.
template <class F>
void for_each_band(const ClBuffer& b, F f) {
  if (!b.banded()) {
    f(b.mem.get(), 0, b.height);
    return;
  }
  for (std::size_t k = 0; k < b.bands.size(); ++k) {
    const int y0 = static_cast<int>(k) * b.band_rows;
    f(b.bands[k].get(), y0, std::min(b.height, y0 + b.band_rows));
  }
}

}  // namespace

std::unique_ptr<ClBuffer> allocate_image(Runtime& rt, PixelType type, int width, int height,
                                         detail::MemoryCounter& memory) {
  auto b = std::make_unique<ClBuffer>();
  b->type = type;
  b->width = width;
  b->height = height;
  const std::size_t bytes = b->bytes(), row = row_bytes(type, width);
  if (bytes <= rt.max_alloc()) {
    b->mem = rt.image_memory(bytes, memory, "an image");
    return b;
  }
  if (row > rt.max_alloc())
    throw Error(ErrorCategory::out_of_memory,
                "opencl: one row of a " + std::string(to_string(type)) + " " + std::to_string(width) + "x" +
                    std::to_string(height) + " image (" + std::to_string(row) +
                    " bytes) exceeds the device's largest allocation of " + std::to_string(rt.max_alloc()) +
                    " bytes on '" + rt.device().name + "'");
  b->band_rows = static_cast<int>(std::min<std::size_t>(rt.max_alloc() / row, static_cast<std::size_t>(height)));
  for (int y0 = 0; y0 < height; y0 += b->band_rows) {
    const int rows = std::min(b->band_rows, height - y0);
    b->bands.push_back(rt.image_memory(row * static_cast<std::size_t>(rows), memory, "an image band"));
  }
  return b;
}

void upload_image(Runtime& rt, ConstImageView src, ClBuffer& dst) {
  const std::size_t ps = pixel_size(src.type), row = row_bytes(src.type, src.width);
  for_each_band(dst, [&](cl_mem mem, int y0, int y1) {
    const auto* s = static_cast<const unsigned char*>(src.data) + ps * src.stride * static_cast<std::size_t>(y0);
    if (src.stride == static_cast<std::size_t>(src.width)) {
      check(clEnqueueWriteBuffer(rt.queue(), mem, CL_TRUE, 0, row * (y1 - y0), s, 0, nullptr, nullptr),
            "clEnqueueWriteBuffer");
    } else {
      const std::size_t origin[3] = {0, 0, 0}, region[3] = {row, static_cast<std::size_t>(y1 - y0), 1};
      check(clEnqueueWriteBufferRect(rt.queue(), mem, CL_TRUE, origin, origin, region, row, 0, ps * src.stride, 0, s, 0,
                                     nullptr, nullptr),
            "clEnqueueWriteBufferRect");
    }
  });
}

void download_image(Runtime& rt, const ClBuffer& src, ImageView dst) {
  const std::size_t ps = pixel_size(dst.type), row = row_bytes(dst.type, dst.width);
  for_each_band(src, [&](cl_mem mem, int y0, int y1) {
    auto* d = static_cast<unsigned char*>(dst.data) + ps * dst.stride * static_cast<std::size_t>(y0);
    if (dst.stride == static_cast<std::size_t>(dst.width)) {
      check(clEnqueueReadBuffer(rt.queue(), mem, CL_TRUE, 0, row * (y1 - y0), d, 0, nullptr, nullptr),
            "clEnqueueReadBuffer");
    } else {
      const std::size_t origin[3] = {0, 0, 0}, region[3] = {row, static_cast<std::size_t>(y1 - y0), 1};
      check(clEnqueueReadBufferRect(rt.queue(), mem, CL_TRUE, origin, origin, region, row, 0, ps * dst.stride, 0, d, 0,
                                    nullptr, nullptr),
            "clEnqueueReadBufferRect");
    }
  });
}

void copy_rows(Runtime& rt, const ClBuffer& src, int y0, int y1, ClBuffer& dst, int dst_y) {
  const std::size_t row = row_bytes(src.type, src.width);
  for (int y = y0; y < y1;) {
    const Where s = locate(src, y), d = locate(dst, dst_y + (y - y0));
    const int n = std::min({s.rows, d.rows, y1 - y});
    check(clEnqueueCopyBuffer(rt.queue(), s.mem, d.mem, row * s.row, row * d.row, row * n, 0, nullptr, nullptr),
          "clEnqueueCopyBuffer(tiler rows)");
    y += n;
  }
}

// ---------------------------------------------------------------- K1

void tiled_morph(Runtime& rt, const ClBuffer& in, ClBuffer& bright, ClBuffer& dark, int w,
                 detail::MemoryCounter& memory) {
  if (!in.banded() && !bright.banded() && !dark.banded()) {
    launch_morph(rt, in, bright, dark, w);
    return;
  }
  const Plan p =
      plan_windows(rt, describe("K1", in.type, in.width, in.height), row_bytes(in.type, in.width), in.height, 2 * w);
  auto wi = window(rt, in.type, in.width, p.rows, memory), wb = window(rt, in.type, in.width, p.rows, memory),
       wd = window(rt, in.type, in.width, p.rows, memory);
  for (const Span& s : spans(p, in.height)) {
    wi->height = wb->height = wd->height = s.b1 - s.b0;
    copy_rows(rt, in, s.b0, s.b1, *wi, 0);
    launch_morph(rt, *wi, *wb, *wd, w);
    copy_rows(rt, *wb, s.y0 - s.b0, s.y1 - s.b0, bright, s.y0);
    copy_rows(rt, *wd, s.y0 - s.b0, s.y1 - s.b0, dark, s.y0);
  }
  rt.finish();  // the windows are released on return
}

// ---------------------------------------------------------------- K2

std::vector<detail::RawCandidate> tiled_select(Runtime& rt, const ClBuffer& response, const ClBuffer* mask,
                                               const detail::SelectArgs& args, SelectScratch& scratch,
                                               detail::MemoryCounter& memory) {
  const int width = response.width, height = response.height, q = args.radius;
  // launch_select's list holds one slot per (q+1)^2 pixels (8 bytes each): it must fit too.
  const std::size_t cols = static_cast<std::size_t>((width + q) / (q + 1));
  const std::size_t slots_per_band = rt.max_alloc() / (cols * 8);  // list rows of (q + 1) image rows
  const long long list_rows = static_cast<long long>(slots_per_band) * (q + 1);
  const bool list_fits = list_rows >= height;
  if (!response.banded() && !(mask && mask->banded()) && list_fits)
    return launch_select(rt, response, mask, args, scratch, memory);
  const Plan p =
      plan_windows(rt, describe("K2", response.type, width, height), row_bytes(response.type, width), height, q, 1, 1,
                   list_rows, " (its candidate list, 8 bytes per (q+1)^2 pixels, is the larger buffer)");
  auto wr = window(rt, response.type, width, p.rows, memory);
  std::unique_ptr<ClBuffer> wm;
  if (mask) wm = window(rt, PixelType::u8, width, p.rows, memory);
  detail::SelectArgs all = args;
  all.max_count = 1 << 30;  // every candidate of the window: halo rows are dropped before the cut
  std::vector<detail::RawCandidate> found;
  for (const Span& s : spans(p, height)) {
    wr->height = s.b1 - s.b0;
    copy_rows(rt, response, s.b0, s.b1, *wr, 0);
    if (wm) {
      wm->height = s.b1 - s.b0;
      copy_rows(rt, *mask, s.b0, s.b1, *wm, 0);
    }
    int kept = 0;
    for (auto c : launch_select(rt, *wr, wm.get(), all, scratch, memory)) {  // SPEC order within the window
      c.y += s.b0;
      if (c.y < s.y0 || c.y >= s.y1 || kept == args.max_count) continue;
      ++kept;
      found.push_back(c);
    }
  }
  detail::spec_order(found, args.max_count);  // over the frame
  // The scratch list was sized for a window; release it so an untiled call sizes its own.
  scratch.list.reset();
  return found;
}

// ---------------------------------------------------------------- K3

std::vector<Fit> tiled_fit(Runtime& rt, const ClBuffer& frame, std::span<const Point> at, const ClFitPlan& plan,
                           detail::MemoryCounter& memory) {
  if (!frame.banded()) return launch_fit(rt, frame, at, plan, memory);
  const int r = plan.templates->params.r;
  const Plan p = plan_windows(rt, describe("K3", frame.type, frame.width, frame.height),
                              row_bytes(frame.type, frame.width), frame.height, r);
  const std::vector<Span> sp = spans(p, frame.height);
  std::vector<std::vector<std::size_t>> of_span(sp.size());  // point indices per window
  for (std::size_t i = 0; i < at.size(); ++i) of_span[static_cast<std::size_t>(at[i].y / p.core)].push_back(i);
  auto wf = window(rt, frame.type, frame.width, p.rows, memory);
  std::vector<Fit> out(at.size());
  for (std::size_t k = 0; k < sp.size(); ++k) {
    if (of_span[k].empty()) continue;
    const Span& s = sp[k];
    wf->height = s.b1 - s.b0;
    copy_rows(rt, frame, s.b0, s.b1, *wf, 0);
    std::vector<Point> local;
    for (std::size_t i : of_span[k]) local.push_back(Point{at[i].x, at[i].y - s.b0});
    std::vector<Fit> fits = launch_fit(rt, *wf, local, plan, memory);
    for (std::size_t j = 0; j < fits.size(); ++j) {
      fits[j].y += s.b0;
      out[of_span[k][j]] = fits[j];
    }
  }
  return out;
}

// ---------------------------------------------------------------- K4

void tiled_horn_schunck(Runtime& rt, const ClBuffer& i1, const ClBuffer& i2, ClBuffer& u, ClBuffer& v,
                        const detail::FlowArgs& args, int fuse, detail::MemoryCounter& memory) {
  const bool banded = i1.banded() || i2.banded() || u.banded() || v.banded() ||
                      (args.magnitude && cl(*args.magnitude).banded()) || (args.mask && cl(*args.mask).banded());
  if (!banded) {
    launch_horn_schunck(rt, i1, i2, u, v, args, fuse, memory);
    return;
  }
  const int width = u.width, height = u.height, iterations = args.params.iterations;
  const bool colour = args.params.variant != FlowVariant::jacobi;
  // Sweeps per round k: as many as keep both halos within half the window, at least 1.
  auto halo_of = [colour](int k) {
    const int h = (colour ? 4 * k : k) + 1;
    return h + (h & 1);  // even: a window's row parity (the colour) equals the frame's
  };
  const std::string what = describe("K4", i1.type, width, height);
  const std::size_t per_row = row_bytes(PixelType::f32, width);  // the widest buffer: f32 flow and derivatives
  const long long fit_rows = static_cast<long long>(std::min(rt.max_alloc(), kWindowCap) / per_row);
  int k = std::max(1, iterations);
  while (k > 1 && 4LL * halo_of(k) > fit_rows) --k;
  const int halo = halo_of(k);
  const Plan p = plan_windows(rt, what, per_row, height, halo, 2, halo);
  const std::vector<Span> sp = spans(p, height);

  auto w1 = window(rt, i1.type, width, p.rows, memory), w2 = window(rt, i2.type, width, p.rows, memory);
  std::unique_ptr<ClBuffer> wu[2] = {window(rt, PixelType::f32, width, p.rows, memory),
                                     window(rt, PixelType::f32, width, p.rows, memory)};
  std::unique_ptr<ClBuffer> wv[2] = {window(rt, PixelType::f32, width, p.rows, memory),
                                     window(rt, PixelType::f32, width, p.rows, memory)};
  std::unique_ptr<ClBuffer> wmag, wmask;
  if (args.magnitude) wmag = window(rt, PixelType::f32, width, p.rows, memory);
  if (args.mask) wmask = window(rt, PixelType::u8, width, p.rows, memory);

  auto gather = [&](int slot, const Span& s) {
    wu[slot]->height = wv[slot]->height = s.b1 - s.b0;
    copy_rows(rt, u, s.b0, s.b1, *wu[slot], 0);
    copy_rows(rt, v, s.b0, s.b1, *wv[slot], 0);
  };
  // Rounds of k sweeps (the last one shorter); with no sweeps, one round for the outputs.
  for (int done = 0, round = 0; round == 0 || done < iterations; ++round) {
    const int sweeps = std::min(k, iterations - done);
    const bool last = done + sweeps >= iterations;
    detail::FlowArgs a = args;
    a.params.iterations = sweeps;
    a.magnitude = last ? wmag.get() : nullptr;
    a.mask = last ? wmask.get() : nullptr;
    // Window j computes from slot j % 2; window j + 1 is gathered before window j's core is
    // written back, and reads no core row of window j - 1 (core >= halo), so every window
    // starts from this round's input.
    gather(0, sp[0]);
    for (std::size_t j = 0; j < sp.size(); ++j) {
      const Span& s = sp[j];
      const int slot = static_cast<int>(j % 2);
      w1->height = w2->height = s.b1 - s.b0;
      copy_rows(rt, i1, s.b0, s.b1, *w1, 0);
      copy_rows(rt, i2, s.b0, s.b1, *w2, 0);
      if (a.magnitude) a.magnitude->height = s.b1 - s.b0;
      if (a.mask) a.mask->height = s.b1 - s.b0;
      launch_horn_schunck(rt, *w1, *w2, *wu[slot], *wv[slot], a, fuse, memory);
      if (j + 1 < sp.size()) gather(1 - slot, sp[j + 1]);
      const int c0 = s.y0 - s.b0, c1 = s.y1 - s.b0;
      copy_rows(rt, *wu[slot], c0, c1, u, s.y0);
      copy_rows(rt, *wv[slot], c0, c1, v, s.y0);
      if (a.magnitude) copy_rows(rt, *wmag, c0, c1, cl(*args.magnitude), s.y0);
      if (a.mask) copy_rows(rt, *wmask, c0, c1, cl(*args.mask), s.y0);
    }
    done += sweeps;
  }
  rt.finish();  // the windows are released on return
}

}  // namespace daa::opencl
