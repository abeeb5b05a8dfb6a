// backends/reference/pyramid_primitives.cpp - the reference backend's K5 primitives: the
// float64 steps of pyramid_flow.cpp on f32 host views (the host runs K5 on them, as on
// every backend, so the reference backend also checks the host's orchestration).
#include <algorithm>

#include "pyramid_flow.h"
#include "reference.h"

namespace daa::reference::pyramid {
namespace {

Field load(ConstImageView f) { return intensities(f); }

void store(const Field& f, ImageView out) {
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x) out.row<float>(y)[x] = static_cast<float>(f.at(x, y));
}

}  // namespace

std::pair<double, double> range(ConstImageView i1, ConstImageView i2) {
  double lo = intensity(i1, 0, 0), hi = lo;
  for (ConstImageView im : {i1, i2})
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x) {
        const double e = intensity(im, x, y);
        lo = std::min(lo, e);
        hi = std::max(hi, e);
      }
  return {lo, hi};
}

void normalise(ConstImageView in, ImageView out, double lo, double hi) {
  Field f = load(in);
  for (double& x : f.values) x = (x - lo) / (hi - lo);
  store(f, out);
}

void blur(ConstImageView in, ImageView out, std::span<const double> weights) { store(blur(load(in), weights), out); }

void reduce(ConstImageView in, ImageView out) { store(reduce(load(in)), out); }

void prolong(ConstImageView coarse, ImageView fine) { store(prolong(load(coarse), fine.width, fine.height), fine); }

void gradient(ConstImageView b, ImageView bx, ImageView by) {
  Field fx, fy;
  gradient(load(b), fx, fy);
  store(fx, bx);
  store(fy, by);
}

void warp(ConstImageView a, ConstImageView b, ConstImageView bx, ConstImageView by, ConstImageView u, ConstImageView v,
          ImageView ix, ImageView iy, ImageView it) {
  Field fx, fy, ft;
  warp(load(a), load(b), load(bx), load(by), load(u), load(v), fx, fy, ft);
  store(fx, ix);
  store(fy, iy);
  store(ft, it);
}

void sweeps(ConstImageView ix, ConstImageView iy, ConstImageView it, ImageView u, ImageView v, const FlowParams& p) {
  Field fu = load(u), fv = load(v);
  horn_schunck_sweeps(load(ix), load(iy), load(it), fu, fv, p);
  store(fu, u);
  store(fv, v);
}

}  // namespace daa::reference::pyramid
