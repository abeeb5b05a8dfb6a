// tests/test_halide.cpp - what only the Halide backends have: registry rows with reasons,
// the error handler, K4's fused tiles against the untiled definition, one 16 MP frame per
// kernel (with the timings printed: measured, never asserted). K1/K2 bit-exactness runs in
// the generic suites (test_morph.cpp, test_select.cpp) on every registered backend.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <random>

#include "backends/backend.h"
#include "backends/reference/reference.h"
#include "harness.h"

// Defined by backends/halide/CMakeLists.txt (build tree only) when the backend is built.
#if DAA_HALIDE_TEST_HOOKS
#include "backends/halide/halide_backend.h"

namespace daa {
namespace {

bool halide_built() {
  for (const auto& e : detail::registry())
    if (e.name == "halide") return true;
  return false;
}

#define DAA_NEED_HALIDE() \
  if (!halide_built()) GTEST_SKIP() << "built without DAA_WITH_HALIDE"

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

TEST(Halide, RegistryRowsWithReasons) {
  DAA_NEED_HALIDE();
  bool cpu = false;
  for (const BackendInfo& b : list_backends()) {
    if (b.name.rfind("halide", 0) != 0) continue;
    SCOPED_TRACE(b.name);
    // Either it runs here, or it says why not.
    if (b.available)
      EXPECT_TRUE(b.reason.empty());
    else
      EXPECT_FALSE(b.reason.empty());
    if (b.name == "halide") {
      cpu = true;
      EXPECT_TRUE(b.available) << b.reason;  // the host CPU is always there
    }
  }
  EXPECT_TRUE(cpu);
  Context ctx = Context::open("halide");
  EXPECT_NE(ctx.device().name.find("Halide"), std::string::npos) << ctx.device().name;
  EXPECT_THROW(Context::open("halide:7"), Error);
}

TEST(Halide, RuntimeErrorBecomesDaaError) {
  DAA_NEED_HALIDE();
  for (const BackendInfo& b : list_backends()) {
    if (b.name.rfind("halide", 0) != 0 || !b.available) continue;
    SCOPED_TRACE(b.name);
    try {
      halide::testing::call_pipeline_with_bad_argument(b.name);
      ADD_FAILURE() << "the pipeline accepted w = 0";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_EQ(e.category(), ErrorCategory::device) << msg;
      // Halide's own message, carried through: it names the parameter and its bound.
      EXPECT_NE(msg.find(b.name + " pipeline morph"), std::string::npos) << msg;
      EXPECT_NE(msg.find("w"), std::string::npos) << msg;
      EXPECT_NE(msg.find("1"), std::string::npos) << msg;
    }
  }
}

// The GPU targets: each built API has its row; where its runtime finds no device (CUDA on a
// machine without an NVIDIA driver), the probe says so with Halide's reason and opening it
// is `unsupported`: the runtime neither aborts nor prints.
TEST(Halide, GpuRowsSayWhetherTheirRuntimeFindsADevice) {
  DAA_NEED_HALIDE();
  int gpu_rows = 0;
  for (const BackendInfo& b : list_backends()) {
    if (b.name.rfind("halide-", 0) != 0) continue;
    SCOPED_TRACE(b.name);
    ++gpu_rows;
    if (b.available) {
      Context ctx = Context::open(b.name);
      EXPECT_FALSE(ctx.device().name.empty());
      EXPECT_NE(ctx.device().driver.find("Halide"), std::string::npos) << ctx.device().driver;
      EXPECT_THROW(Context::open(b.name + ":3"), Error);
      continue;
    }
    EXPECT_NE(b.reason.find("Halide"), std::string::npos) << b.reason;
    try {
      Context::open(b.name);
      ADD_FAILURE() << "opened without a device";
    } catch (const Error& e) {
      EXPECT_EQ(e.category(), ErrorCategory::unsupported) << e.what();
    }
  }
  std::printf("[halide] %d GPU target rows\n", gpu_rows);
}

// halide-vulkan: Halide 21.0.0's Vulkan allocator cuts a region that it re-uses for a request
// 1-63 bytes smaller (backends/halide/README.md, "halide-vulkan"); the backend keeps every
// allocation a multiple of 64 bytes. Frames a few bytes smaller each time, allocated and
// freed in turn in one context, land in each other's freed regions: K1 must stay bit-exact
// on every one (with the allocator's default settings 297 of 300 such calls were wrong).
TEST(Halide, VulkanFramesOfShrinkingSizes) {
  DAA_NEED_HALIDE();
  DAA_OPEN_OR_SKIP(ctx, "halide-vulkan");
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : {PixelType::u8, PixelType::f32})
    for (int wd = 97; wd >= 61; wd -= 3) {
      const int ht = 5 + wd % 4, w = 1 + wd % 3;
      SCOPED_TRACE(test::trace(
          "halide-vulkan", seed,
          std::string(to_string(t)) + " " + std::to_string(wd) + "x" + std::to_string(ht) + " w=" + std::to_string(w)));
      const HostImage in = test::spotty_image(t, wd, ht, rng);
      HostImage b(t, wd, ht), d(t, wd, ht);
      reference::morph(in.view(), b.view(), d.view(), w);
      const Image dev = ctx.upload(in);
      Image bright = test::poisoned(ctx, t, wd, ht), dark = test::poisoned(ctx, t, wd, ht);
      ctx.morph(dev, bright, dark, MorphParams{w});
      EXPECT_EQ(test::bit_difference(ctx.download(bright), b), "");
      EXPECT_EQ(test::bit_difference(ctx.download(dark), d), "");
    }
}

TEST(Halide, LexicographicGaussSeidelIsUnsupported) {
  DAA_NEED_HALIDE();
  Context ctx = Context::open("halide");
  const HostImage a(PixelType::u8, 5, 4);
  const Image i = ctx.upload(a);
  FlowParams p;
  p.variant = FlowVariant::gauss_seidel_lex;
  try {
    ctx.horn_schunck(i, i, p);
    FAIL() << "gauss_seidel_lex ran";
  } catch (const Error& e) {
    EXPECT_EQ(e.category(), ErrorCategory::unsupported) << e.what();
  }
}

// Max |a - b| over u and v, relative to the largest |u|, |v| of b.
double flow_difference(const FlowResult& a, const FlowResult& b, Context& ca, Context& cb, double* scale) {
  double worst = 0, big = 0;
  for (int k = 0; k < 2; ++k) {
    const HostImage x = ca.download(k ? a.v : a.u), y = cb.download(k ? b.v : b.u);
    for (int r = 0; r < x.height(); ++r)
      for (int c = 0; c < x.width(); ++c) {
        const double p = x.at<float>(c, r), q = y.at<float>(c, r);
        if (!std::isfinite(p)) return INFINITY;  // an unwritten (poisoned) element
        worst = std::max(worst, std::abs(p - q));
        big = std::max(big, std::abs(q));
      }
  }
  *scale = big;
  return worst;
}

// Fused tiles, and the untiled passes of several sweeps per call, == the definition (one
// full-image sweep per call), per variant. All run the same float32 operations
// per pixel per sweep in the same order; the only freedom is the compiler's FMA contraction
// and vector/scalar epilogue code, a few ulp per sweep. A sweep is an averaging (its
// error gain is below 1), so after N sweeps the difference stays at N * a few ulp of the
// flow scale: 1e-5 relative (80 ulp) for N <= 19 is a bound with a wide margin, while a
// wrong halo or seam puts an O(1) relative error into every tile boundary.
TEST(Halide, FusedTilesEqualUntiledDefinition) {
  DAA_NEED_HALIDE();
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  Context fused = Context::open("halide,k4=fused");  // auto would pick untiled at these sizes
  Context untiled = Context::open("halide,k4=untiled");
  Context single = Context::open("halide,k4=single");
  std::vector<std::pair<int, int>> sizes = test::odd_sizes();
  sizes.push_back({523, 301});  // several 256 x 64 tiles, none whole at the right/bottom
  for (FlowVariant var : {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor})
    for (PixelType t : {PixelType::u8, PixelType::f32})
      for (auto [w, h] : sizes)
        for (int iters : {1, 8, 19}) {
          SCOPED_TRACE(test::trace("halide", seed,
                                   std::string(to_string(var)) + " " + to_string(t) + " " + std::to_string(w) + "x" +
                                       std::to_string(h) + " N=" + std::to_string(iters)));
          const HostImage a = test::spotty_image(t, w, h, rng), b = test::spotty_image(t, w, h, rng);
          FlowParams p;
          p.variant = var;
          p.iterations = iters;
          p.alpha = 0.05;
          p.omega = 1.7;
          const FlowResult rs = single.horn_schunck(single.upload(a), single.upload(b), p);
          for (Context* c : {&fused, &untiled}) {
            const FlowResult r = c->horn_schunck(c->upload(a), c->upload(b), p);
            double scale = 0;
            const double d = flow_difference(r, rs, *c, single, &scale);
            EXPECT_LE(d, 1e-5 * std::max(scale, 1e-3))
                << (c == &fused ? "fused" : "untiled") << " against single, scale " << scale;
          }
        }
}

// Against the reference (float64) where it is built: float32 per sweep loses ~1e-7
// relative, and the iteration does not amplify it (see above); 1e-4 relative to the flow
// scale after 20 sweeps leaves a wide margin and is far below any algorithmic difference
// (one sweep more or less changes the flow by ~1e-2 relative on these frames).
TEST(Halide, FlowAgainstReference) {
  DAA_NEED_HALIDE();
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  Context ref = Context::open("reference");
  Context hl = Context::open("halide");
  for (FlowVariant var : {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor})
    for (auto [w, h] : std::vector<std::pair<int, int>>{{1, 1}, {1, 9}, {37, 29}, {300, 70}}) {
      SCOPED_TRACE(
          test::trace("halide", seed, std::string(to_string(var)) + " " + std::to_string(w) + "x" + std::to_string(h)));
      const HostImage a = test::spotty_image(PixelType::u16, w, h, rng),
                      b = test::spotty_image(PixelType::u16, w, h, rng);
      FlowParams p;
      p.variant = var;
      p.iterations = 20;
      FlowResult rr;
      try {
        rr = ref.horn_schunck(ref.upload(a), ref.upload(b), p);
      } catch (const Error& e) {
        if (e.category() == ErrorCategory::unsupported) GTEST_SKIP() << "reference K4: " << e.what();
        throw;
      }
      const FlowResult rh = hl.horn_schunck(hl.upload(a), hl.upload(b), p);
      double scale = 0;
      const double d = flow_difference(rh, rr, hl, ref, &scale);
      EXPECT_LE(d, 1e-4 * std::max(scale, 1e-3)) << "scale " << scale;
    }
}

// K3 on windows that hold exactly a model of the grid: b + s T(x - u0, y - v0; sx, sy) with
// (sx, sy) a grid cell. The search must find that cell and centre, and b, s to float32
// accuracy: the window sums run over 225 terms of size <= 1 (relative error ~225 * 6e-8),
// and the 2x2 solve on the centred window is well conditioned for these sigmas (the
// template is far from flat), so 1e-4 relative on b and s, and an SSE below 1e-8 (225
// residuals of ~1e-6), have margin; a wrong cell or centre gives an SSE of ~1e-3 or more.
TEST(Halide, FitRecoversPlantedGridModels) {
  DAA_NEED_HALIDE();
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  Context ctx = Context::open("halide");
  const FitParams fp;  // r = 7, sigma 0.5 + 0.25 k, k < 15
  const int W = 211, H = 97;
  HostImage frame(PixelType::f32, W, H);
  struct Planted {
    int x, y, u0, v0, kx, ky;
    double b, s;
  };
  std::vector<Planted> planted;
  std::uniform_int_distribution<int> cell(0, fp.sigma_count - 1), off(-2, 2);
  std::uniform_real_distribution<double> bg(0.1, 0.5), amp(0.5, 3.0);
  for (int gy = 0; gy < 4; ++gy)
    for (int gx = 0; gx < 10; ++gx)
      planted.push_back({12 + gx * 20, 12 + gy * 23, off(rng), off(rng), cell(rng), cell(rng), bg(rng),
                         amp(rng) * (rng() % 2 ? 1 : -1)});
  for (const Planted& p : planted) {
    const double sx = fp.sigma_min + p.kx * fp.sigma_step, sy = fp.sigma_min + p.ky * fp.sigma_step;
    for (int v = -fp.r; v <= fp.r; ++v)
      for (int u = -fp.r; u <= fp.r; ++u) {
        const double x = u - p.u0, y = v - p.v0;
        const double T = std::exp(-x * x / (2 * sx * sx) - y * y / (2 * sy * sy)) / (2 * 3.14159265358979 * sx * sy);
        frame.at<float>(p.x + u, p.y + v) = static_cast<float>(p.b + p.s * T);
      }
  }
  std::vector<Point> at;
  for (const Planted& p : planted) at.push_back({p.x, p.y});
  const std::vector<Fit> fits = ctx.fit(ctx.upload(frame), at, fp);
  ASSERT_EQ(fits.size(), planted.size());
  for (std::size_t k = 0; k < fits.size(); ++k) {
    const Planted& p = planted[k];
    const Fit& f = fits[k];
    SCOPED_TRACE(test::trace("halide", seed, "window " + std::to_string(k)));
    EXPECT_EQ(f.x, p.x);
    EXPECT_EQ(f.u0, p.u0);
    EXPECT_EQ(f.v0, p.v0);
    EXPECT_EQ(f.sigma_x_index, p.kx);
    EXPECT_EQ(f.sigma_y_index, p.ky);
    EXPECT_NEAR(f.descriptor[0], p.b, 1e-4 * std::abs(p.b));
    EXPECT_NEAR(f.descriptor[1], p.s, 1e-4 * std::abs(p.s));
    EXPECT_DOUBLE_EQ(f.descriptor[2], fp.sigma_min + p.kx * fp.sigma_step);
    EXPECT_DOUBLE_EQ(f.descriptor[3], fp.sigma_min + p.ky * fp.sigma_step);
    const double sx = f.descriptor[2], sy = f.descriptor[3];
    const double sbr = (std::abs(p.b) + std::abs(p.s) / (2 * 3.14159265358979 * sx * sy)) / std::abs(p.b);
    EXPECT_NEAR(f.descriptor[4], sbr, 1e-4 * sbr);
    EXPECT_LT(f.sse, 1e-8);
  }
  // Refinement starts from this grid cell and matches the reference's (float64 LM on both).
  FitParams refine = fp;
  refine.refine = 3;
  const auto refined = ctx.fit(ctx.upload(frame), at, refine);
  Context ref = Context::open("reference");
  const auto expected = ref.fit(ref.upload(frame), at, refine);
  ASSERT_EQ(refined.size(), expected.size());
  for (std::size_t i = 0; i < refined.size(); ++i) EXPECT_LE(refined[i].sse, expected[i].sse * (1 + 1e-6) + 1e-12);
}

// One 16 MP frame per kernel. K1 and K2 are checked bit-exact at 16 MP by the generic
// suites; here K4 fused == untiled at 16 MP, and the times are printed.
TEST(Halide, SixteenMegapixelFlowAndTimings) {
  DAA_NEED_HALIDE();
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("halide", seed, "4096x4096"));
  std::mt19937_64 rng(seed);
  const int W = 4096, H = 4096;
  Context ctx = Context::open("halide");
  Context untiled = Context::open("halide,k4=untiled");

  for (PixelType t : {PixelType::u8, PixelType::f32}) {
    const Image in = ctx.upload(test::spotty_image(t, W, H, rng));
    Image b = ctx.create_image(t, W, H), d = ctx.create_image(t, W, H);
    ctx.morph(in, b, d);
    double best = 1e30, cpu = 0;
    for (int k = 0; k < 5; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const std::clock_t c0 = std::clock();
      ctx.morph(in, b, d);
      const double ms = ms_since(t0);
      if (ms < best) best = ms, cpu = 1e3 * double(std::clock() - c0) / CLOCKS_PER_SEC;
    }
    // CPU time of all threads too: this machine is shared, wall time alone says little.
    std::printf("[halide timing] K1 16 MP %s: %.2f ms wall (best of 5), %.2f ms CPU\n", to_string(t), best, cpu);
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    const auto c = ctx.select(b, Polarity::bright, {});
    std::printf("[halide timing] K2 16 MP %s: %.2f ms wall, %.2f ms CPU, %zu candidates\n", to_string(t), ms_since(t0),
                1e3 * double(std::clock() - c0) / CLOCKS_PER_SEC, c.size());
  }

  {  // K3: fits per second at the default grid, windows spread over the 16 MP frame.
    const Image in = ctx.upload(test::spotty_image(PixelType::u8, W, H, rng));
    std::vector<Point> at;
    for (int k = 0; k < 20000; ++k) at.push_back({int(rng() % W), int(rng() % H)});
    const FitPlan plan = ctx.make_fit_plan({});
    ctx.fit(in, at, plan);
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<Fit> fits = ctx.fit(in, at, plan);
    const double ms = ms_since(t0);
    std::printf("[halide timing] K3 16 MP u8, 20000 fits: %.1f ms (%.2f M fits/s)\n", ms, at.size() / ms / 1e3);
    for (const Fit& f : fits) EXPECT_TRUE(std::isfinite(f.sse) && f.sse >= 0);
  }

  const HostImage a = test::spotty_image(PixelType::f32, W, H, rng), b = test::spotty_image(PixelType::f32, W, H, rng);
  const Image ia = ctx.upload(a), ib = ctx.upload(b);
  FlowParams p;
  p.variant = FlowVariant::jacobi;
  p.iterations = 16;
  auto t0 = std::chrono::steady_clock::now();
  const FlowResult rf = ctx.horn_schunck(ia, ib, p);
  const double fused_ms = ms_since(t0);
  const Image ua = untiled.upload(a), ub = untiled.upload(b);
  t0 = std::chrono::steady_clock::now();
  const FlowResult ru = untiled.horn_schunck(ua, ub, p);
  const double untiled_ms = ms_since(t0);
  std::printf("[halide timing] K4 16 MP jacobi x16: fused %.1f ms (%.2f Gpixel-it/s), untiled %.1f ms (%.2f)\n",
              fused_ms, 16.0 * W * H / fused_ms / 1e6, untiled_ms, 16.0 * W * H / untiled_ms / 1e6);
  double scale = 0;
  const double diff = flow_difference(rf, ru, ctx, untiled, &scale);
  EXPECT_LE(diff, 1e-5 * std::max(scale, 1e-3)) << "scale " << scale;
  for (FlowVariant var : {FlowVariant::gauss_seidel, FlowVariant::sor}) {
    p.variant = var;
    p.iterations = 4;
    t0 = std::chrono::steady_clock::now();
    ctx.horn_schunck(ia, ib, p);
    const double ms = ms_since(t0);
    std::printf("[halide timing] K4 16 MP %s x4: %.1f ms (%.2f Gpixel-it/s)\n", to_string(var), ms,
                4.0 * W * H / ms / 1e6);
  }
}

}  // namespace
}  // namespace daa

#endif  // DAA_HALIDE_TEST_HOOKS
