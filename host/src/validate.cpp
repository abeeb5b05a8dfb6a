#include "validate.h"

#include <sstream>

namespace daa::detail {

void fail(const std::string& message) { throw Error(ErrorCategory::invalid_argument, message); }

std::string describe(const ConstImageView& v) {
  std::ostringstream s;
  s << to_string(v.type) << " " << v.width << "x" << v.height << " (stride " << v.stride << ")";
  return s.str();
}

void check_size(const char* wname, long long width, const char* hname, long long height) {
  if (width < 1 || width > kMaxSide)
    fail(std::string(wname) + " = " + std::to_string(width) + " is outside [1, " + std::to_string(kMaxSide) + "]");
  if (height < 1 || height > kMaxSide)
    fail(std::string(hname) + " = " + std::to_string(height) + " is outside [1, " + std::to_string(kMaxSide) + "]");
  if (width * height > kMaxPixels)
    fail(std::string(wname) + " x " + hname + " = " + std::to_string(width) + "x" + std::to_string(height) +
         " exceeds " + std::to_string(kMaxPixels) + " pixels");
}

void check_view(const char* argument, const ConstImageView& view) {
  const std::string a(argument);
  if (view.type != PixelType::u8 && view.type != PixelType::u16 && view.type != PixelType::f32)
    fail(a + ".type = " + std::to_string(static_cast<int>(view.type)) + " is not a pixel type (u8, u16, f32)");
  check_size((a + ".width").c_str(), view.width, (a + ".height").c_str(), view.height);
  if (view.stride < static_cast<std::size_t>(view.width))
    fail(a + ".stride = " + std::to_string(view.stride) + " is below its width " + std::to_string(view.width));
  if (view.data == nullptr) fail(a + ".data is null");
}

void check_range(const char* argument, long long value, long long lo, long long hi) {
  if (value < lo || value > hi)
    fail(std::string(argument) + " = " + std::to_string(value) + " is outside [" + std::to_string(lo) + ", " +
         std::to_string(hi) + "]");
}

static std::string num(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

void check_positive_finite(const char* argument, double value) {
  if (!(value > 0.0) || !std::isfinite(value))
    fail(std::string(argument) + " = " + num(value) + " must be finite and > 0");
}

void check_finite(const char* argument, const ConstImageView& view) {
  if (view.type != PixelType::f32) return;
  for (int y = 0; y < view.height; ++y) {
    const float* row = view.row<float>(y);
    for (int x = 0; x < view.width; ++x)
      if (!std::isfinite(row[x]))
        fail(std::string(argument) + " pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") = " + num(row[x]) +
             " is not finite (f32 pixels must be finite)");
  }
}

void check_params(const MorphParams& p) { check_range("w", p.w, 1, 64); }

void check_params(const SelectParams& p) {
  if (!std::isfinite(p.threshold)) fail("threshold = " + num(p.threshold) + " must be finite");
  check_range("radius", p.radius, 1, 256);
  check_range("max_count", p.max_count, 1, 1 << 24);
}

void check_params(const FitParams& p) {
  check_range("r", p.r, 1, 32);
  check_positive_finite("sigma_min", p.sigma_min);
  if (!(p.sigma_step > 0.0) || !std::isfinite(p.sigma_step))
    fail("sigma_step = " + num(p.sigma_step) + " must be finite and > 0 (the sigma grid must increase)");
  check_range("sigma_count", p.sigma_count, 1, 64);
  check_range("refine", p.refine, 0, 1000);
}

void check_params(const FlowParams& p) {
  check_positive_finite("alpha", p.alpha);
  check_range("iterations", p.iterations, 0, 100000);
  if (p.variant != FlowVariant::jacobi && p.variant != FlowVariant::gauss_seidel && p.variant != FlowVariant::sor &&
      p.variant != FlowVariant::gauss_seidel_lex)
    fail("variant = " + std::to_string(static_cast<int>(p.variant)) +
         " is unknown (jacobi, gauss_seidel, sor, gauss_seidel_lex)");
  if (p.variant == FlowVariant::sor && (!(p.omega > 0.0 && p.omega < 2.0)))
    fail("omega = " + num(p.omega) + " is outside (0, 2)");
  if (!(p.tau >= 0.0) || !std::isfinite(p.tau)) fail("tau = " + num(p.tau) + " must be finite and >= 0");
}

void check_params(const PyramidFlowParams& p) {
  check_positive_finite("alpha", p.alpha);
  check_range("warps", p.warps, 1, 100);
  check_range("iterations", p.iterations, 0, 100000);
  if (p.variant != FlowVariant::jacobi && p.variant != FlowVariant::gauss_seidel && p.variant != FlowVariant::sor)
    fail("variant = " + std::string(to_string(p.variant)) + " is not a K5 variant (jacobi, gauss_seidel, sor)");
  if (p.variant == FlowVariant::sor && (!(p.omega > 0.0 && p.omega < 2.0)))
    fail("omega = " + num(p.omega) + " is outside (0, 2)");
  check_range("levels", p.levels, 0, 32);
  if (!(p.presmooth >= 0.0 && p.presmooth <= 10.0))
    fail("presmooth = " + num(p.presmooth) + " is outside [0, 10] (px; 0 = no presmoothing)");
  if (!(p.tau >= 0.0) || !std::isfinite(p.tau)) fail("tau = " + num(p.tau) + " must be finite and >= 0");
}

}  // namespace daa::detail
