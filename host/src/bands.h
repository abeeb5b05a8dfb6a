// host/src/bands.h - every kernel on images a backend holds as row bands (bands.cpp): the
// Context calls these, which call the backend directly when nothing is banded.
#pragma once

#include <span>
#include <vector>

#include "../../backends/backend.h"

namespace daa::detail {

void banded_morph(Backend& be, const Buffer& in, Buffer& bright, Buffer& dark, const MorphParams& params);
std::vector<RawCandidate> banded_select(Backend& be, const Buffer& response, const Buffer* mask,
                                        const SelectArgs& args);
std::vector<Fit> banded_fit(Backend& be, const Buffer& frame, std::span<const Point> at, const FitTemplates& t,
                            const void* plan);
void banded_horn_schunck(Backend& be, const Buffer& i1, const Buffer& i2, Buffer& u, Buffer& v, const FlowArgs& args);

}  // namespace daa::detail
