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

/// K4 (horn_schunck.cpp): u, v hold the initial flow on entry, the result on return.
/// Computes in float64 (see the function's comment).
void horn_schunck(ConstImageView i1, ConstImageView i2, ImageView u, ImageView v, const FlowParams& params);

/// f(I) of one pixel: u8 / 255, u16 / 65535, f32 as given.
double intensity(ConstImageView image, int x, int y);
/// Ĩ: f(I) read through the replicate boundary.
double intensity_clamped(ConstImageView image, int x, int y);

/// The registry row of this backend.
detail::BackendEntry registry_entry();

}  // namespace daa::reference
