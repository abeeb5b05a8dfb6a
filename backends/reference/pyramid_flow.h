// backends/reference/pyramid_flow.h - K5's steps in float64 (SPEC K5), one function per
// step, so the reference backend's primitives and the tests can call each on its own.
#pragma once

#include <span>
#include <utility>
#include <vector>

#include "daa/image.h"
#include "flow_field.h"

namespace daa::reference::pyramid {

/// f(I) of every pixel as a field.
Field intensities(ConstImageView image);
/// SPEC K5 step 2: the normalised weights exp(-t^2 / 2 sigma^2), t in [-ceil(3 sigma), ceil(3 sigma)].
std::vector<double> gaussian_weights(double sigma);
/// SPEC K5 step 2: separable blur with `weights` (odd count, centre in the middle), rows then
/// columns, replicate border.
Field blur(const Field& in, std::span<const double> weights);
/// SPEC K5 step 3: the 2x2 mean onto a ceil(W/2) x ceil(H/2) field (replicate).
Field reduce(const Field& in);
/// SPEC K5 step 4: 2 * bilinear(coarse, (x - 1/2) / 2, (y - 1/2) / 2) on a W x H field.
Field prolong(const Field& coarse, int width, int height);
/// SPEC K5 step 5: central differences Bx, By (replicate).
void gradient(const Field& b, Field& bx, Field& by);
/// SPEC K5 step 6: Keys' cubic convolution (a = -0.5) of f at (px, py), replicate outside.
double bicubic(const Field& f, double px, double py);
/// SPEC K5 step 5: Ix, Iy, It of one warp at the flow (u, v).
void warp(const Field& a, const Field& b, const Field& bx, const Field& by, const Field& u, const Field& v, Field& ix,
          Field& iy, Field& it);

/// The reference backend's K5 primitives (backend.h) on host views: each loads f32 fields
/// into float64, runs the step above and stores f32 (pyramid_primitives.cpp).
std::pair<double, double> range(ConstImageView i1, ConstImageView i2);
void normalise(ConstImageView in, ImageView out, double lo, double hi);
void blur(ConstImageView in, ImageView out, std::span<const double> weights);
void reduce(ConstImageView in, ImageView out);
void prolong(ConstImageView coarse, ImageView fine);
void gradient(ConstImageView b, ImageView bx, ImageView by);
void warp(ConstImageView a, ConstImageView b, ConstImageView bx, ConstImageView by, ConstImageView u, ConstImageView v,
          ImageView ix, ImageView iy, ImageView it);
void sweeps(ConstImageView ix, ConstImageView iy, ConstImageView it, ImageView u, ImageView v, const FlowParams& p);

}  // namespace daa::reference::pyramid
