// tests/harness.h - the backend-parameterised harness (DESIGN.md): each kernel suite runs
// the reference and every backend built on the same fresh seeded input, poisons outputs
// before a run, compares, and names backend and seed on failure.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "daa/daa.h"

namespace daa::test {

/// Every backend name in the registry (the reference too: its host path is checked as well).
std::vector<std::string> all_backends();
/// all_backends(), then every variant each backend declares for `kernel` ("K1".."K5") as an
/// open spec: "opencl,k1=local", "vulkan,k4=plain", "halide,k4=untiled", ... (its registry
/// row's OptionSpec::variants). The suite of that kernel runs on all of them, so each variant
/// meets the same parameter edges, odd sizes and 16 MP frames as the backend's default.
std::vector<std::string> backends_and_variants(const std::string& kernel);
/// The backend name of an open spec: "opencl,k1=local" -> "opencl", "vulkan:1" -> "vulkan".
std::string backend_of_spec(const std::string& spec);
/// The gtest name of a backend parameter: "halide-opencl" -> "halide_opencl" (gtest allows
/// only letters, digits and '_').
std::string backend_test_name(const ::testing::TestParamInfo<std::string>& info);
/// Names listed in DAA_REQUIRE_BACKENDS (comma separated): missing ones fail, not skip.
bool required(const std::string& backend);
/// The names in DAA_REQUIRE_BACKENDS, in order (empty when it is not set).
std::vector<std::string> required_backends();

/// Options the harness appends whenever it opens `backend` (test_vulkan.cpp turns on the
/// validation layer this way for every Vulkan context of the process).
void add_default_options(const std::string& backend, const std::string& options);
/// Context::open(spec) with the default options of spec's backend appended.
Context open(const std::string& spec);

/// Opens `backend` into `out`, or leaves it empty after GTEST_SKIP (ADD_FAILURE when the
/// backend is required).
void open_or_skip(const std::string& backend, std::optional<Context>& out);
#define DAA_OPEN_OR_SKIP(ctx, name)           \
  std::optional<::daa::Context> ctx##_opt;    \
  ::daa::test::open_or_skip(name, ctx##_opt); \
  if (!ctx##_opt) return;                     \
  ::daa::Context& ctx = *ctx##_opt

/// A fresh seed per test (DAA_TEST_SEED fixes it to replay a failure).
std::uint64_t fresh_seed();

/// Uniform random pixels. levels > 0 draws from that many distinct values (ties).
HostImage random_image(PixelType type, int width, int height, std::mt19937_64& rng, int levels = 0);
/// A random image with a few planted Gaussian spots, bright and dark.
HostImage spotty_image(PixelType type, int width, int height, std::mt19937_64& rng);

/// A device image of the given shape filled with a poison pattern (0xA5 bytes; NaN for f32)
/// so an element the kernel fails to write is caught.
Image poisoned(Context& ctx, PixelType type, int width, int height);

/// Empty when a == b bit for bit; else where they first differ and how many differ.
std::string bit_difference(const HostImage& a, const HostImage& b);

/// "backend=opencl seed=1234 size=17x5 type=u8", for SCOPED_TRACE.
std::string trace(const std::string& backend, std::uint64_t seed, const std::string& what = "");

/// Sizes every kernel suite covers: 1x1, 1xN, Nx1, primes, not multiples of any tile.
std::vector<std::pair<int, int>> odd_sizes();

/// All pixel types.
inline const std::vector<PixelType> kAllTypes = {PixelType::u8, PixelType::u16, PixelType::f32};

}  // namespace daa::test
