// host/src/validate.h - argument checks shared by the host API. Every message names the
// argument, its value and the allowed range.
#pragma once

#include <cmath>
#include <string>

#include "daa/error.h"
#include "daa/image.h"
#include "daa/kernels.h"

namespace daa::detail {

/// Largest frame side and pixel count accepted (16 MP frames and a generous margin).
inline constexpr int kMaxSide = 1 << 16;
inline constexpr long long kMaxPixels = 1LL << 28;

[[noreturn]] void fail(const std::string& message);

/// "u8 640x480 (stride 640)".
std::string describe(const ConstImageView& view);

void check_size(const char* wname, long long width, const char* hname, long long height);
void check_view(const char* argument, const ConstImageView& view);
void check_range(const char* argument, long long value, long long lo, long long hi);
void check_positive_finite(const char* argument, double value);
/// Throws if an f32 view holds a NaN or infinity (names the first one).
void check_finite(const char* argument, const ConstImageView& view);

void check_params(const MorphParams& p);
void check_params(const SelectParams& p);
void check_params(const FitParams& p);
void check_params(const FlowParams& p);
void check_params(const PyramidFlowParams& p);

}  // namespace daa::detail
