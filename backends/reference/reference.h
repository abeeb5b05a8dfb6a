// backends/reference/reference.h - the scalar reference: plain C++ that reads like SPEC.md.
// Each kernel is a free function on host views (one file per kernel) so tests and the
// benchmark's plain-loop peer can call it directly; reference_backend.cpp wraps them.
#pragma once

#include <span>
#include <vector>

#include "../backend.h"

namespace daa::reference {

/// K1 (morph.cpp): M+ into bright, M- into dark; all three of one type and size.
void morph(ConstImageView in, ImageView bright, ImageView dark, int w);

/// K2 (select.cpp): candidates of R in SPEC order, at most args.max_count.
std::vector<detail::RawCandidate> select(ConstImageView response, const ConstImageView* mask,
                                         const detail::SelectArgs& args);

/// K3 (fit.cpp): grid search, optional LM refinement, descriptor, for one window centre.
Fit fit(ConstImageView frame, Point at, const detail::FitTemplates& templates);

/// The float64 end of K3 from a grid cell chosen elsewhere (fit.cpp): re-solves the cell's
/// (b, s) in float64, then SSE, FitParams::refine LM steps and the descriptor, overwriting f.
/// `window` holds f(Ĩ) over the (2r+1)^2 window around (f.x, f.y), row-major; f.u0, f.v0 and
/// the sigma indices must be set. Device backends that search the grid in float32 finish
/// refined fits with it: near the optimum LM resolves SSE differences below float32's rounding.
void refine_fit(std::span<const double> window, Fit& f, const detail::FitTemplates& templates);

/// refine_fit for each fit, with the windows read from a host copy of the frame.
void refine_fits(ConstImageView frame, std::span<Fit> fits, const detail::FitTemplates& templates);

/// K4 (horn_schunck.cpp): u, v hold the initial flow on entry, the result on return.
/// Computes in float64 (see the function's comment).
void horn_schunck(ConstImageView i1, ConstImageView i2, ImageView u, ImageView v, const FlowParams& params);

/// K5 (pyramid_flow.cpp): coarse-to-fine Horn-Schunck with warping, float64 throughout;
/// u, v (f32, the frames' size) receive the level-0 flow.
void horn_schunck_pyramid(ConstImageView i1, ConstImageView i2, ImageView u, ImageView v,
                          const PyramidFlowParams& params);

/// f(I) of one pixel: u8 / 255, u16 / 65535, f32 as given.
double intensity(ConstImageView image, int x, int y);
/// Ĩ: f(I) read through the replicate boundary.
double intensity_clamped(ConstImageView image, int x, int y);

/// The registry row of this backend.
detail::BackendEntry registry_entry();

}  // namespace daa::reference
