// daa/kernels.h - parameters and results of the kernels (SPEC.md K1-K5).
#pragma once

#include "daa/export.h"

#include <array>
#include <cstdint>
#include <string>

namespace daa {

// ---------------------------------------------------------------- K1 morphological filter

/// K1 parameters. The window of each 1-D opening/closing is 2w+1 (paper: w = 2).
struct MorphParams {
  int w = 2;  ///< allowed range [1, 64]
};

// ---------------------------------------------------------------- K2 candidate selection

/// Which response map a candidate came from.
enum class Polarity : std::uint8_t { bright, dark };
DAA_API const char* to_string(Polarity polarity);

/// K2 parameters.
struct SelectParams {
  /// A pixel is a candidate only if f(R) > threshold, with f(R) = R/255 (u8), R/65535 (u16),
  /// R (f32): the same threshold means the same thing for every pixel type.
  double threshold = 0.02;
  int radius = 7;        ///< suppression radius q, allowed range [1, 256]
  int max_count = 1000;  ///< keep the first n candidates, allowed range [1, 2^24]
};

/// One K2 candidate. `response` is f(R(p)) (see SelectParams::threshold).
struct Candidate {
  int x = 0;
  int y = 0;
  double response = 0.0;
  Polarity polarity = Polarity::bright;
  bool operator==(const Candidate&) const = default;
};

/// A pixel position (for K3 fits requested by position).
struct Point {
  int x = 0;
  int y = 0;
};

// ---------------------------------------------------------------- K3 Gaussian fit

/// K3 parameters: window half-size r, sigma grid {sigma_min + k*sigma_step, k < sigma_count},
/// m Levenberg-Marquardt refinement steps.
struct FitParams {
  int r = 7;                 ///< allowed range [1, 32]
  double sigma_min = 0.5;    ///< > 0
  double sigma_step = 0.25;  ///< > 0 (the grid must increase)
  int sigma_count = 15;      ///< allowed range [1, 64]
  int refine = 0;            ///< LM steps m, allowed range [0, 1000]
};

/// Number of values in a K3 descriptor.
inline constexpr int kDescriptorSize = 19;

/// Names of the 19 descriptor values, in SPEC order ("b", "s", "sigma_x", ...).
DAA_API const std::array<const char*, kDescriptorSize>& descriptor_names();

/// One K3 result.
struct Fit {
  int x = 0;  ///< candidate (window centre) position in the frame
  int y = 0;
  /// (b, s, sx, sy, SBR, s+min, s+max, s-min, s-max, s+UL, s+UR, s+LL, s+LR, s+C,
  ///  s-UL, s-UR, s-LL, s-LR, s-C) in SPEC order; b and s in f(I) units.
  std::array<double, kDescriptorSize> descriptor{};
  double sse = 0.0;  ///< sum of squared residuals of the returned fit
  int u0 = 0;        ///< model centre in window coordinates ("centre")
  int v0 = 0;
  int sigma_x_index = 0;  ///< grid cell the search chose (before refinement)
  int sigma_y_index = 0;
};

// ---------------------------------------------------------------- K4 Horn-Schunck

/// Iteration scheme (SPEC K4).
enum class FlowVariant : std::uint8_t { jacobi, gauss_seidel, sor, gauss_seidel_lex };
DAA_API const char* to_string(FlowVariant variant);
/// Parses "jacobi", "gauss_seidel", "sor", "gauss_seidel_lex"; throws daa::Error otherwise.
DAA_API FlowVariant parse_flow_variant(const std::string& name);

/// K4 parameters. Intensities are f(I) (in [0, 1] for integer frames), so alpha is in those
/// units too.
struct FlowParams {
  double alpha = 0.02;   ///< smoothness, > 0 and finite
  int iterations = 100;  ///< full sweeps, allowed range [0, 100000]
  FlowVariant variant = FlowVariant::gauss_seidel;
  double omega = 1.9;           ///< SOR relaxation, only for variant sor, in (0, 2)
  bool want_magnitude = false;  ///< also return |w|^2 = u^2 + v^2
  bool want_mask = false;       ///< also return the u8 mask |w|^2 > tau (0 or 255)
  double tau = 1.0;             ///< mask threshold on |w|^2 in px^2, >= 0
};

// ---------------------------------------------------------------- K5 coarse-to-fine Horn-Schunck

/// K5 parameters (SPEC K5): a Gaussian pyramid, and at each level `warps` bicubic warps of
/// the second frame, each followed by `iterations` K4 sweeps on the linearised equations.
/// Intensities are normalised to [0, 1] over both frames, so alpha is in those units.
struct PyramidFlowParams {
  double alpha = 0.0275;                            ///< smoothness at every level, > 0 and finite (IPOL's 7 on 0-255)
  int warps = 5;                                    ///< warps per level, allowed range [1, 100]
  int iterations = 40;                              ///< K4 sweeps per warp, allowed range [0, 100000]
  FlowVariant variant = FlowVariant::gauss_seidel;  ///< jacobi, gauss_seidel or sor
  double omega = 1.9;                               ///< SOR relaxation, only for variant sor, in (0, 2)
  int levels = 0;               ///< 0 = as many as fit (SPEC K5 step 3), else at most this many, [0, 32]
  double presmooth = 0.8;       ///< sigma0 of the Gaussian on both frames in px, [0, 10]; 0 = none
  bool want_magnitude = false;  ///< also return |w|^2 = u^2 + v^2
  bool want_mask = false;       ///< also return the u8 mask |w|^2 > tau (0 or 255)
  double tau = 1.0;             ///< mask threshold on |w|^2 in px^2, >= 0
};

/// The number of pyramid levels K5 uses for a W x H frame: 1 + floor(log2(min(W, H) / 16))
/// (1 when min(W, H) < 16), capped by `levels` when that is > 0.
DAA_API int pyramid_level_count(int width, int height, int levels);

}  // namespace daa
