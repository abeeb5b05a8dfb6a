// The Vulkan backend's own checks (issue 4): validation layer on and silent, device
// selection, allocation failure, both memory paths, no leaks, and K4's fused schedule
// against the plain one and against a float64 reading of SPEC K4.
// The generic kernel suites (test_morph.cpp, test_select.cpp, ...) run on "vulkan" too;
// this file turns the validation layer on for the whole test binary before any context.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <future>
#include <map>
#include <numbers>

#include "backends/backend.h"
#include "backends/reference/reference.h"
#include "harness.h"
#include "host/src/access.h"

extern "C" {
[[gnu::weak]] std::size_t daa_vulkan_validation_message_count();
[[gnu::weak]] int daa_vulkan_test_allocate(void* backend, std::size_t bytes);
}

namespace daa {
namespace {

// Before main(): every Vulkan context the harness opens in this process runs under
// VK_LAYER_KHRONOS_validation (the backend's validation option).
const bool kValidationOn = [] {
  test::add_default_options("vulkan", "validation=1");
  return true;
}();

// The backend's C hooks (backends/vulkan/vulkan_backend.h), declared weak: daa_tests links the
// backend's objects, and where it is not built the hooks are null.
using CountFn = std::size_t (*)();
using AllocFn = int (*)(void*, std::size_t);
CountFn message_count_fn() { return &daa_vulkan_validation_message_count; }
AllocFn test_allocate_fn() { return &daa_vulkan_test_allocate; }

std::size_t messages() {
  const CountFn f = message_count_fn();
  return f ? f() : 0;
}

bool vulkan_built() {
  for (const auto& b : list_backends())
    if (b.name == "vulkan") return true;
  return false;
}

#define VULKAN_OR_SKIP(ctx)                                               \
  if (!vulkan_built()) GTEST_SKIP() << "the vulkan backend is not built"; \
  DAA_OPEN_OR_SKIP(ctx, "vulkan")

// Any validation message in the whole run fails it, also one emitted while a context is
// destroyed (the object tracker reports leaked handles at vkDestroyDevice/Instance).
class ValidationSilent : public ::testing::Environment {
 public:
  void TearDown() override {
    EXPECT_TRUE(kValidationOn);
    EXPECT_EQ(messages(), 0u) << "Vulkan validation messages were reported during the run";
  }
};
const auto* const kEnv = ::testing::AddGlobalTestEnvironment(new ValidationSilent);

// ---------------------------------------------------------------- device and errors

TEST(Vulkan, ProbeListsDevicesAndValidationIsOn) {
  VULKAN_OR_SKIP(ctx);
  EXPECT_NE(message_count_fn(), nullptr);
  bool listed = false;
  for (const auto& b : list_backends())
    if (b.name == "vulkan") listed = b.available && !b.devices.empty();
  EXPECT_TRUE(listed);
  EXPECT_FALSE(ctx.device().name.empty());
  EXPECT_TRUE(ctx.usable());
  EXPECT_EQ(messages(), 0u);
}

// No driver: the registry says why, naming what the loader was pointed at.
TEST(Vulkan, NoDriverIsUnsupportedAndSaysWhy) {
  if (!vulkan_built()) GTEST_SKIP() << "the vulkan backend is not built";
  const char* old = std::getenv("VK_ICD_FILENAMES");
  const std::string saved = old ? old : "";
  setenv("VK_ICD_FILENAMES", "/nonexistent/daa_test_icd.json", 1);
  BackendInfo info;
  for (const auto& b : list_backends())
    if (b.name == "vulkan") info = b;
  std::string open_error;
  try {
    test::open("vulkan");
  } catch (const Error& e) {
    open_error = e.what();
    EXPECT_EQ(e.category(), ErrorCategory::unsupported);
  }
  if (old)
    setenv("VK_ICD_FILENAMES", saved.c_str(), 1);
  else
    unsetenv("VK_ICD_FILENAMES");
  EXPECT_FALSE(info.available);
  EXPECT_NE(info.reason.find("/nonexistent/daa_test_icd.json"), std::string::npos) << info.reason;
  EXPECT_NE(open_error.find("/nonexistent/daa_test_icd.json"), std::string::npos) << open_error;
}

// The loader is dlopen()ed (vk_loader.cpp): where it cannot be opened the registry says
// `unsupported` with the reason, Context::open fails the same way, the reference backend is
// untouched, and without the option the backend opens again. The loader option names the
// file to open; a missing one stands for a machine without libvulkan.so.1.
TEST(Vulkan, MissingLoaderIsUnsupported) {
  if (!vulkan_built()) GTEST_SKIP() << "the vulkan backend is not built";
  const std::string want = "no Vulkan loader: /nonexistent/libvulkan.so.1 not found";
  std::string open_error;
  ErrorCategory category = ErrorCategory::device;
  try {
    test::open("vulkan,loader=/nonexistent/libvulkan.so.1");
  } catch (const Error& e) {
    open_error = e.what();
    category = e.category();
  }
  Context ref = Context::open("reference");
  EXPECT_EQ(category, ErrorCategory::unsupported);
  EXPECT_NE(open_error.find(want), std::string::npos) << open_error;
  HostImage in(PixelType::u8, 9, 7);
  in.at<std::uint8_t>(4, 3) = 200;
  EXPECT_EQ(ref.download(ref.morph(ref.upload(in)).bright).at<std::uint8_t>(4, 3), 200);
  DAA_OPEN_OR_SKIP(ctx, "vulkan");
  EXPECT_TRUE(ctx.usable());
  EXPECT_EQ(messages(), 0u);
}

TEST(Vulkan, DeviceSelectors) {
  if (!vulkan_built()) GTEST_SKIP() << "the vulkan backend is not built";
  DAA_OPEN_OR_SKIP(first, "vulkan:0");
  const std::string name = first.device().name;
  // A substring of the name, in another case, picks the same device.
  std::string part = name.substr(0, std::min<std::size_t>(4, name.size()));
  for (char& c : part) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  EXPECT_EQ(test::open("vulkan:" + part).device().name, name);
  EXPECT_FALSE(test::open("vulkan").device().name.empty());
  for (const char* bad : {"vulkan:99", "vulkan:no-such-device-here"}) {
    try {
      Context::open(bad);
      ADD_FAILURE() << bad << " opened";
    } catch (const Error& e) {
      EXPECT_EQ(e.category(), ErrorCategory::invalid_argument) << e.what();
      // The message names the selector and lists the devices there are.
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(messages(), 0u);
}

TEST(Vulkan, AllocationFailureIsOutOfMemoryAndContextStaysUsable) {
  VULKAN_OR_SKIP(ctx);
  const AllocFn alloc = test_allocate_fn();
  ASSERT_NE(alloc, nullptr);
  const std::size_t held = ctx.memory_stats().current;
  // 1 PiB: more than any heap.
  EXPECT_EQ(alloc(&detail::backend_of(ctx), std::size_t{1} << 50), static_cast<int>(ErrorCategory::out_of_memory) + 1);
  EXPECT_EQ(alloc(&detail::backend_of(ctx), 4096), 0);
  EXPECT_EQ(ctx.memory_stats().current, held);  // nothing half-allocated stays counted
  // No image the API allows (<= 2^28 pixels, 1 GiB as f32) is refused for its size any more:
  // one allocation holds 2 GiB on lavapipe and kernels bind bands of rows (VulkanBands).
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("vulkan", seed));
  std::mt19937_64 rng(seed);
  const HostImage in = test::spotty_image(PixelType::u8, 45, 29, rng);
  HostImage b(PixelType::u8, 45, 29), d(PixelType::u8, 45, 29);
  reference::morph(in.view(), b.view(), d.view(), 2);
  EXPECT_TRUE(ctx.usable());
  EXPECT_EQ(test::bit_difference(ctx.download(ctx.morph(ctx.upload(in)).bright), b), "");
  EXPECT_EQ(messages(), 0u);
}

TEST(Vulkan, MemoryIsAccounted) {
  VULKAN_OR_SKIP(ctx);
  const std::size_t before = ctx.memory_stats().current;
  {
    Image a = ctx.create_image(PixelType::f32, 100, 50);
    EXPECT_GE(ctx.memory_stats().current, before + 100 * 50 * 4);
  }
  EXPECT_EQ(ctx.memory_stats().current, before);
  EXPECT_GE(ctx.memory_stats().peak, before + 100 * 50 * 4);
}

// Destroying a context that made images, plans and ran kernels leaves nothing for the
// object tracker to report.
TEST(Vulkan, NoLeakUnderObjectTracker) {
  if (!vulkan_built()) GTEST_SKIP() << "the vulkan backend is not built";
  const std::size_t before = messages();
  {
    DAA_OPEN_OR_SKIP(ctx, "vulkan");
    std::mt19937_64 rng(test::fresh_seed());
    const HostImage a = test::spotty_image(PixelType::u16, 70, 33, rng),
                    b = test::spotty_image(PixelType::u16, 70, 33, rng);
    const Image da = ctx.upload(a), db = ctx.upload(b);
    const MorphMaps maps = ctx.morph(da);
    ctx.select(maps.bright, Polarity::bright);
    FlowParams fp;
    fp.iterations = 3;
    fp.want_mask = fp.want_magnitude = true;
    const FlowResult f = ctx.horn_schunck(da, db, fp);
    EXPECT_TRUE(f.mask.valid());
  }
  EXPECT_EQ(messages(), before);
}

// The staging path (device-local buffers, copies through host-visible ones) gives the same
// bits as the unified path lavapipe takes by default.
TEST(Vulkan, StagingPathMatchesReference) {
  if (!vulkan_built()) GTEST_SKIP() << "the vulkan backend is not built";
  std::optional<Context> opened;
  test::open_or_skip("vulkan,force_staging=1", opened);
  if (!opened) return;
  Context& ctx = *opened;
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("vulkan(staging)", seed));
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes) {
    const HostImage in = test::spotty_image(t, 131, 67, rng);
    HostImage b(t, 131, 67), d(t, 131, 67);
    reference::morph(in.view(), b.view(), d.view(), 3);
    const MorphMaps maps = ctx.morph(ctx.upload(in), MorphParams{3});
    EXPECT_EQ(test::bit_difference(ctx.download(maps.bright), b), "");
    EXPECT_EQ(test::bit_difference(ctx.download(maps.dark), d), "");
    SelectParams sp;
    sp.threshold = 0.01;
    sp.radius = 2;
    ConstImageView bv = b.view();
    const auto expect = reference::select(bv, nullptr, detail::make_select_args(t, sp));
    const auto got = ctx.select(maps.bright, Polarity::bright, sp);
    ASSERT_EQ(got.size(), expect.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].x, expect[i].x);
      EXPECT_EQ(got[i].y, expect[i].y);
    }
  }
  EXPECT_EQ(messages(), 0u);
}

// Every w the API allows is bit-exact. The direct form ran past llvmpipe's 65535 loop
// iterations per invocation from w = 25 on and was silently cut short; wide windows now take
// van Herk/Gil-Werman (morph.comp). Covered: both sides of the switch, w = 24/25 (the old
// break), w = 64 (the API's maximum), windows wider than the image, odd sizes, every type;
// and the van Herk form forced on w = 24 (option k1_direct_max=0), where the direct
// form is also exact. (Not on w < 9: lavapipe's LLVM then unrolls it into a function that
// takes minutes to compile, f32 w = 5 over 5 min; the backend never runs it there.)
TEST(Vulkan, MorphEveryWindowBitExact) {
  VULKAN_OR_SKIP(ctx);
  Context van_herk = test::open("vulkan,k1_direct_max=0");
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  struct Case {
    int w, width, height;
    const char* direct_max;
  };
  const Case cases[] = {{8, 37, 29, nullptr}, {9, 37, 29, nullptr}, {24, 53, 41, nullptr}, {25, 53, 41, nullptr},
                        {33, 1, 67, nullptr}, {47, 97, 1, nullptr}, {64, 61, 43, nullptr}, {24, 29, 37, "0"}};
  for (PixelType t : test::kAllTypes)
    for (const Case& c : cases) {
      SCOPED_TRACE(test::trace("vulkan", seed,
                               std::string(to_string(t)) + " " + std::to_string(c.width) + "x" +
                                   std::to_string(c.height) + " w=" + std::to_string(c.w) +
                                   (c.direct_max ? " direct_max=0" : "")));
      // Spots on a background, and noise (distinct values: an off-by-one window shows).
      const bool spotty = (&c - cases) % 2 == 0;
      const HostImage in =
          spotty ? test::spotty_image(t, c.width, c.height, rng) : test::random_image(t, c.width, c.height, rng);
      HostImage b(t, c.width, c.height), d(t, c.width, c.height);
      reference::morph(in.view(), b.view(), d.view(), c.w);
      Context& on = c.direct_max ? van_herk : ctx;
      const MorphMaps maps = on.morph(on.upload(in), MorphParams{c.w});
      EXPECT_EQ(test::bit_difference(on.download(maps.bright), b), "");
      EXPECT_EQ(test::bit_difference(on.download(maps.dark), d), "");
    }
  EXPECT_EQ(messages(), 0u);
}

// Buffers above maxStorageBufferRange (128 MiB on lavapipe): every kernel binds bands of
// rows. The option max_range_bytes lowers the range so a 301x419 frame splits (96 KiB: u8 maps in
// 2 bands, f32 arrays in 6+, K4's colour tiles with their 16-row halos in 7) and the split
// path runs in CI. K1, K2 bit-exact against the reference; K3 and K4 against the same
// backend unbanded, bit for bit (each output is computed by the same operations on the same
// values, only the bound window moves), and K4 also within flow_tolerance of float64.
Context open_banded(const char* range, const std::string& more = "") {
  return test::open(std::string("vulkan,max_range_bytes=") + range + more);
}

void flow_f64(const HostImage& i1, const HostImage& i2, const FlowParams& p, std::vector<double>& u,
              std::vector<double>& v);
double flow_tolerance(int iterations, double magnitude);

TEST(VulkanBands, EveryKernelSplitsBeyondTheDescriptorRange) {
  VULKAN_OR_SKIP(whole);
  Context banded = open_banded("98304");
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  const int w = 301, h = 419;
  for (PixelType t : test::kAllTypes) {
    SCOPED_TRACE(test::trace("vulkan(banded)", seed, std::string(to_string(t)) + " 301x419"));
    const HostImage img = test::spotty_image(t, w, h, rng);
    for (int mw : {2, 9}) {  // direct and van Herk K1
      HostImage b(t, w, h), d(t, w, h);
      reference::morph(img.view(), b.view(), d.view(), mw);
      const MorphMaps maps = banded.morph(banded.upload(img), MorphParams{mw});
      EXPECT_EQ(test::bit_difference(banded.download(maps.bright), b), "") << "w = " << mw;
      EXPECT_EQ(test::bit_difference(banded.download(maps.dark), d), "") << "w = " << mw;
    }
    // The whole frame pipeline (K1, K2 with a mask, K3) against the unbanded context.
    HostImage mask(PixelType::u8, w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) mask.at<std::uint8_t>(x, y) = (x + 3 * y) % 7 != 0;
    PipelineConfig cfg;
    cfg.width = w;
    cfg.height = h;
    cfg.type = t;
    cfg.select.threshold = 0.02;
    cfg.select.radius = 11;
    FramePipeline pb = banded.make_pipeline(cfg), pw = whole.make_pipeline(cfg);
    const Image mb = banded.upload(mask), mwh = whole.upload(mask);
    const FrameResult rb = pb.run(img, &mb), rw = pw.run(img, &mwh);
    // K2 against the reference too.
    HostImage b(t, w, h), d(t, w, h);
    reference::morph(img.view(), b.view(), d.view(), cfg.morph.w);
    const ConstImageView mv = mask.view();
    std::vector<Candidate> expect;
    for (Polarity pol : {Polarity::bright, Polarity::dark})
      for (const auto& c : reference::select(pol == Polarity::bright ? b.view() : d.view(), &mv,
                                             detail::make_select_args(t, cfg.select)))
        expect.push_back({c.x, c.y, c.response / pixel_scale(t), pol});
    ASSERT_GT(expect.size(), 3u);
    EXPECT_EQ(rb.candidates, expect);
    EXPECT_EQ(rw.candidates, expect);
    ASSERT_EQ(rb.fits.size(), rw.fits.size());
    for (std::size_t i = 0; i < rb.fits.size(); ++i) {
      EXPECT_EQ(rb.fits[i].descriptor, rw.fits[i].descriptor) << "fit " << i;
      EXPECT_EQ(rb.fits[i].sse, rw.fits[i].sse) << "fit " << i;
    }
  }
  // K4: every schedule, banded against unbanded and against float64.
  const HostImage a = test::spotty_image(PixelType::u8, w, h, rng);
  HostImage a2(PixelType::u8, w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) a2.at<std::uint8_t>(x, y) = a.at<std::uint8_t>(std::max(0, x - 1), y);
  for (FlowVariant var : {FlowVariant::jacobi, FlowVariant::sor})
    for (const char* path : {"plain", "fused"}) {
      SCOPED_TRACE(test::trace("vulkan(banded)", seed, std::string(to_string(var)) + " " + path + " u8 301x419"));
      FlowParams p;
      p.variant = var;
      p.alpha = 0.05;
      p.omega = 1.6;
      p.iterations = 7;
      p.want_magnitude = p.want_mask = true;
      p.tau = 1e-4;
      Context bp = open_banded("98304", std::string(",k4=") + path), wp = test::open(std::string("vulkan,k4=") + path);
      const FlowResult fb = bp.horn_schunck(bp.upload(a), bp.upload(a2), p);
      const FlowResult fw = wp.horn_schunck(wp.upload(a), wp.upload(a2), p);
      const HostImage ub = bp.download(fb.u), vb = bp.download(fb.v);
      EXPECT_EQ(test::bit_difference(ub, wp.download(fw.u)), "");
      EXPECT_EQ(test::bit_difference(vb, wp.download(fw.v)), "");
      EXPECT_EQ(test::bit_difference(bp.download(fb.magnitude), wp.download(fw.magnitude)), "");
      EXPECT_EQ(test::bit_difference(bp.download(fb.mask), wp.download(fw.mask)), "");
      std::vector<double> ru, rv;
      flow_f64(a, a2, p, ru, rv);
      double mag = 0, err = 0;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          mag = std::max({mag, std::abs(ru[y * w + x]), std::abs(rv[y * w + x])});
          err = std::max(
              {err, std::abs(ub.at<float>(x, y) - ru[y * w + x]), std::abs(vb.at<float>(x, y) - rv[y * w + x])});
        }
      EXPECT_LE(err, flow_tolerance(p.iterations, mag)) << "max |u|,|v| = " << mag;
    }
  EXPECT_EQ(messages(), 0u);
}

// The real range (no knob): a 6000x6000 f32 frame is 144 MB per image, above lavapipe's
// 128 MiB. Too slow for CI (the reference K1 alone takes tens of seconds); run by hand with
// --gtest_also_run_disabled_tests.
TEST(VulkanBands, DISABLED_RealRangeF32ThirtySixMegapixel) {
  VULKAN_OR_SKIP(ctx);
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("vulkan", seed, "f32 6000x6000"));
  std::mt19937_64 rng(seed);
  const HostImage img = test::spotty_image(PixelType::f32, 6000, 6000, rng);
  HostImage b(PixelType::f32, 6000, 6000), d(PixelType::f32, 6000, 6000);
  reference::morph(img.view(), b.view(), d.view(), 2);
  const MorphMaps maps = ctx.morph(ctx.upload(img));
  EXPECT_EQ(test::bit_difference(ctx.download(maps.bright), b), "");
  EXPECT_EQ(test::bit_difference(ctx.download(maps.dark), d), "");
  SelectParams sp;
  ConstImageView bv = b.view();
  const auto expect = reference::select(bv, nullptr, detail::make_select_args(PixelType::f32, sp));
  const auto got = ctx.select(maps.bright, Polarity::bright, sp);
  ASSERT_EQ(got.size(), expect.size());
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_TRUE(got[i].x == expect[i].x && got[i].y == expect[i].y) << i;
  EXPECT_EQ(messages(), 0u);
}

// A window that cannot fit the range even alone is refused, naming the range.
TEST(VulkanBands, RowsTooLongForTheRangeAreUnsupported) {
  VULKAN_OR_SKIP(whole);
  (void)whole;
  Context banded = open_banded("4096");
  const Image big = banded.upload(HostImage(PixelType::f32, 1000, 40));  // 4 KB rows, 160 KB
  try {
    banded.morph(big);
    ADD_FAILURE() << "morph ran";
  } catch (const Error& e) {
    EXPECT_EQ(e.category(), ErrorCategory::unsupported) << e.what();
    EXPECT_NE(std::string(e.what()).find("4096"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(banded.usable());
  EXPECT_EQ(messages(), 0u);
}

// K2 at large radii: a pixel's window scan is (2q+1)^2 reads, past llvmpipe's 65535 loop
// iterations per invocation from q ~ 128 (see morph.comp); a cut-short scan would report a
// pixel that a larger one far down its window beats. Planted: a weak peak near the top
// left, a strong one near the bottom right inside its window, noise below the threshold.
TEST(Vulkan, SelectLargeRadiusScansTheWholeWindow) {
  VULKAN_OR_SKIP(ctx);
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("vulkan", seed, "f32 277x263 q=256"));
  std::mt19937_64 rng(seed);
  HostImage r = test::random_image(PixelType::f32, 277, 263, rng);
  for (int y = 0; y < r.height(); ++y)
    for (int x = 0; x < r.width(); ++x) r.at<float>(x, y) *= 0.01f;  // below the threshold
  // (5, 3)'s scan meets (258, 258) after ~259 x 262 = 68k reads at q = 256.
  r.at<float>(5, 3) = 0.5f;
  r.at<float>(258, 258) = 0.9f;
  r.at<float>(140, 130) = 0.7f;
  // q = 256, 150: one pixel per invocation; q = 83: the widest radius with 16 pixels per
  // invocation for f32 (backends/vulkan/select.cpp), its scans reading rows as uvec4.
  for (int q : {256, 150, 83}) {
    SelectParams sp;
    sp.threshold = 0.1;
    sp.radius = q;
    ConstImageView rv = r.view();
    const auto expect = reference::select(rv, nullptr, detail::make_select_args(PixelType::f32, sp));
    const auto got = ctx.select(ctx.upload(r), Polarity::bright, sp);
    ASSERT_EQ(got.size(), expect.size()) << "q = " << q;
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].x, expect[i].x) << "q = " << q;
      EXPECT_EQ(got[i].y, expect[i].y) << "q = " << q;
    }
  }
  EXPECT_EQ(messages(), 0u);
}

TEST(Vulkan, GaussSeidelLexIsReferenceOnly) {
  VULKAN_OR_SKIP(ctx);
  HostImage a(PixelType::u8, 8, 8);
  const Image d = ctx.upload(a);
  FlowParams fp;
  fp.variant = FlowVariant::gauss_seidel_lex;
  try {
    ctx.horn_schunck(d, d, fp);
    ADD_FAILURE() << "gauss_seidel_lex ran";
  } catch (const Error& e) {
    EXPECT_EQ(e.category(), ErrorCategory::unsupported) << e.what();
    EXPECT_NE(std::string(e.what()).find("gauss_seidel_lex"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------- K3

// SPEC K3 (grid search, m = 0) read literally in float64, with the gap between the best and
// the second-best cell so that parameters are compared only where the best is separated.
struct Fit64 {
  double b, s, sse, gap;
  int kx, ky, u0, v0;
  std::array<double, kDescriptorSize> d;
};

Fit64 fit_f64(const HostImage& img, Point c, const FitParams& p) {
  const int r = p.r, side = 2 * r + 1, N = side * side, K = p.sigma_count;
  std::vector<double> V(N);
  double mu = 0;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u)
      mu += V[(v + r) * side + u + r] = reference::intensity_clamped(img.view(), c.x + u, c.y + v);
  mu /= N;
  // Centre, first in raster order; for integer pixels compared exactly as |N I - Σ I| (a
  // rounded μ, float or double, breaks exact ties V_i + V_j = 2μ at random).
  int arg = 0;
  const double scale = pixel_scale(img.type());
  auto key = [&](int i) {
    if (img.type() == PixelType::f32) return std::abs(V[i] - mu);
    double isum = 0;
    for (double x : V) isum += std::round(x * scale);
    return std::abs(N * std::round(V[i] * scale) - isum);
  };
  for (int i = 0; i < N; ++i)
    if (key(i) > key(arg)) arg = i;
  const int u0 = arg % side - r, v0 = arg / side - r;
  auto sig = [&](int k) { return p.sigma_min + k * p.sigma_step; };
  auto T = [&](int kx, int ky, int u, int v) {
    const double x = u - u0, y = v - v0, sx = sig(kx), sy = sig(ky);
    return std::exp(-x * x / (2 * sx * sx) - y * y / (2 * sy * sy)) / (2 * std::numbers::pi * sx * sy);
  };
  Fit64 best{};
  double second = INFINITY;
  best.sse = INFINITY;
  for (int kx = 0; kx < K; ++kx)
    for (int ky = 0; ky < K; ++ky) {
      double st = 0, stt = 0, stv = 0;
      for (int v = -r; v <= r; ++v)
        for (int u = -r; u <= r; ++u) {
          const double t = T(kx, ky, u, v);
          st += t;
          stt += t * t;
          stv += t * (V[(v + r) * side + u + r] - mu);
        }
      const double s = N * stv / (N * stt - st * st), bc = -st * s / N;
      double sse = 0;
      for (int v = -r; v <= r; ++v)
        for (int u = -r; u <= r; ++u) {
          const double d = bc + s * T(kx, ky, u, v) - (V[(v + r) * side + u + r] - mu);
          sse += d * d;
        }
      if (sse < best.sse) {
        second = best.sse;
        best.sse = sse;
        best.b = bc + mu;
        best.s = s;
        best.kx = kx;
        best.ky = ky;
      } else if (sse < second) {
        second = sse;
      }
    }
  best.gap = second - best.sse;
  best.u0 = u0;
  best.v0 = v0;
  double sp[5] = {}, sm[5] = {};
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u) {
      const double d = best.b + best.s * T(best.kx, best.ky, u, v) - V[(v + r) * side + u + r];
      const int reg = u < 0 && v < 0 ? 0 : u > 0 && v < 0 ? 1 : u < 0 && v > 0 ? 2 : u > 0 && v > 0 ? 3 : -1;
      for (int k : {reg, std::abs(u) <= r / 2 && std::abs(v) <= r / 2 ? 4 : -1})
        if (k >= 0) sp[k] += std::max(0.0, d), sm[k] += std::max(0.0, -d);
    }
  const double bref = std::max(std::abs(best.b), 1e-6), sx = sig(best.kx), sy = sig(best.ky);
  auto L = [&](double v) { return std::log(std::max(v, 1e-6) / bref); };
  best.d = {best.b,
            best.s,
            sx,
            sy,
            (bref + std::abs(best.s) / (2 * std::numbers::pi * sx * sy)) / bref,
            L(*std::min_element(sp, sp + 5)),
            L(*std::max_element(sp, sp + 5)),
            L(*std::min_element(sm, sm + 5)),
            L(*std::max_element(sm, sm + 5)),
            L(sp[0]),
            L(sp[1]),
            L(sp[2]),
            L(sp[3]),
            L(sp[4]),
            L(sm[0]),
            L(sm[1]),
            L(sm[2]),
            L(sm[3]),
            L(sm[4])};
  return best;
}

// Tolerances, from the arithmetic: the device sums N = (2r+1)^2 float32 terms in a fixed
// order, each of magnitude <= 1 (f(I) in [0, 1]), so a sum is off by at most ~N eps
// (eps = 2^-24) of its terms' scale. SPEC: the achieved SSE may not be worse than the
// reference's by more than a relative 1e-4 (plus N^2 eps^2 absolute for a near-perfect fit);
// where the best cell leads the next by more than that, the cell must match, b and the
// region sums S (recovered as exp(s_Y) max(|b|, eps)) agree within 8 N eps; b and s see
// below.
// f(Ĩ) at window offset (u, v) around `at`, and the window's mean, in float64.
double window_value(const HostImage& img, Point at, int u, int v) {
  return reference::intensity_clamped(img.view(), at.x + u, at.y + v);
}
double window_mean(const HostImage& img, Point at, int r) {
  double sum = 0;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u) sum += window_value(img, at, u, v);
  return sum / ((2 * r + 1) * (2 * r + 1));
}

TEST(VulkanFit, GridSearchMatchesFloat64) {
  VULKAN_OR_SKIP(ctx);
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (auto [w, h] : std::vector<std::pair<int, int>>{{1, 1}, {5, 3}, {61, 37}})
      // r = 1 with σ up to 4 px: the template is nearly flat on a 3x3 window; fit.comp sums
      // ΣTV' in a centred basis so b and s keep the "4 rounding sources" bound there too
      // (the plain sum missed it: s off by 3.3e-5 relative, seed 597967003982927347).
      for (int r : {1, 3, 7}) {
        SCOPED_TRACE(test::trace(
            "vulkan", seed,
            std::string(to_string(t)) + " " + std::to_string(w) + "x" + std::to_string(h) + " r=" + std::to_string(r)));
        const HostImage img = test::spotty_image(t, w, h, rng);
        FitParams p;
        p.r = r;
        p.sigma_count = r == 3 ? 64 : 15;  // 64: the largest grid, one σ per thread of a group
        std::vector<Point> at;
        std::uniform_int_distribution<int> ux(0, w - 1), uy(0, h - 1);
        for (int i = 0; i < 40; ++i) at.push_back({ux(rng), uy(rng)});
        at.push_back({0, 0});
        at.push_back({w - 1, h - 1});
        const auto fits = ctx.fit(ctx.upload(img), at, ctx.make_fit_plan(p));
        ASSERT_EQ(fits.size(), at.size());
        const int N = (2 * r + 1) * (2 * r + 1);
        const double tol = 8.0 * N * 0x1p-24;
        for (std::size_t i = 0; i < at.size(); ++i) {
          SCOPED_TRACE("candidate (" + std::to_string(at[i].x) + ", " + std::to_string(at[i].y) + ")");
          const Fit64 ref = fit_f64(img, at[i], p);
          const Fit& f = fits[i];
          EXPECT_EQ(f.x, at[i].x);
          EXPECT_EQ(f.y, at[i].y);
          // A centre within float32 rounding of the top |V - mu| (1e-6, as in test_fit.cpp) is a
          // legitimate choice for a float32 mean; that fit belongs to another centre.
          if (f.u0 != ref.u0 || f.v0 != ref.v0) {
            const double m = window_mean(img, at[i], r);
            const double top = std::abs(window_value(img, at[i], ref.u0, ref.v0) - m);
            ASSERT_GT(std::abs(window_value(img, at[i], f.u0, f.v0) - m), top - 1e-6)
                << "centre differs beyond rounding";
            continue;
          }
          // Selection rounding at 8 ulp of sum Vc^2 (see tests/test_fit.cpp, compare()).
          double energy = 0;
          {
            const double m = window_mean(img, at[i], r);
            for (int v = -r; v <= r; ++v)
              for (int u = -r; u <= r; ++u) energy += std::pow(window_value(img, at[i], u, v) - m, 2);
          }
          EXPECT_LE(f.sse, ref.sse * (1 + 1e-4) + N * N * 0x1p-48 + tol * tol + 8 * 0x1p-24 * energy)
              << "b " << f.descriptor[0] << " " << ref.b << " s " << f.descriptor[1] << " " << ref.s << " k "
              << f.sigma_x_index << "," << f.sigma_y_index << " vs " << ref.kx << "," << ref.ky;
          EXPECT_EQ(f.u0, ref.u0);
          EXPECT_EQ(f.v0, ref.v0);
          if (ref.gap <= 1e-4 * ref.sse + tol * tol + 8 * 0x1p-24 * energy) continue;
          ASSERT_EQ(f.sigma_x_index, ref.kx);
          ASSERT_EQ(f.sigma_y_index, ref.ky);
          // b and the model's peak s / (2π σx σy) are quotients of such sums (4 rounding
          // sources), at the scale of the window plus the peak.
          const double area = 2 * std::numbers::pi * ref.d[2] * ref.d[3], peak = std::abs(ref.s) / area;
          EXPECT_NEAR(f.descriptor[0], ref.b, 4 * tol * (1 + peak));
          EXPECT_NEAR(f.descriptor[1], ref.s, 4 * tol * (1 + peak) * area);
          EXPECT_DOUBLE_EQ(f.descriptor[2], ref.d[2]);
          EXPECT_DOUBLE_EQ(f.descriptor[3], ref.d[3]);
          const double bref = std::max(std::abs(ref.b), 1e-6);
          // A region sum of n <= N residuals D = b + sT - V moves by at most n |Δb| + |Δs| ΣT
          // (ΣT <= 1: T is a normalised Gaussian) from the fit's own differences, plus its
          // own summation error.
          const double tol_sum = N * std::abs(f.descriptor[0] - ref.b) + std::abs(f.descriptor[1] - ref.s) + tol;
          for (int k = 5; k < kDescriptorSize; ++k)
            EXPECT_NEAR(std::exp(f.descriptor[k]) * bref, std::exp(ref.d[k]) * bref, tol_sum) << "descriptor " << k;
        }
      }
  EXPECT_EQ(messages(), 0u);
}

// Refinement (m > 0) runs on the host in float64 from the device's grid cell, in Context::fit
// and inside the frame pipeline alike: both must give the same fits for the same candidates.
TEST(VulkanFit, PipelineRefinesLikeFit) {
  VULKAN_OR_SKIP(ctx);
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("vulkan", seed));
  std::mt19937_64 rng(seed);
  const HostImage img = test::spotty_image(PixelType::u16, 211, 97, rng);
  PipelineConfig cfg;
  cfg.width = img.width();
  cfg.height = img.height();
  cfg.type = PixelType::u16;
  cfg.select.threshold = 0.05;
  cfg.fit.refine = 5;
  FramePipeline pipe = ctx.make_pipeline(cfg);
  const FrameResult r = pipe.run(img);
  ASSERT_FALSE(r.candidates.empty());
  const auto fits = ctx.fit(ctx.upload(img), r.candidates, ctx.make_fit_plan(cfg.fit));
  ASSERT_EQ(fits.size(), r.fits.size());
  for (std::size_t i = 0; i < fits.size(); ++i) {
    EXPECT_EQ(fits[i].descriptor, r.fits[i].descriptor) << "fit " << i;
    EXPECT_EQ(fits[i].sse, r.fits[i].sse) << "fit " << i;
  }
}

// A plan outliving its context releases its device buffer first (no leak, no crash).
TEST(VulkanFit, PlanOutlivesContext) {
  if (!vulkan_built()) GTEST_SKIP() << "the vulkan backend is not built";
  const std::size_t before = messages();
  FitPlan plan;
  {
    DAA_OPEN_OR_SKIP(ctx, "vulkan");
    plan = ctx.make_fit_plan({});
  }
  EXPECT_EQ(messages(), before);
}

// ---------------------------------------------------------------- frame pipeline

// The device pipeline (K1 and K2 in one command buffer, K3 in a second) gives the same
// candidates as the reference kernels and the same fits as this backend's own K3 call.
TEST(VulkanPipeline, MatchesKernelsWithMask) {
  VULKAN_OR_SKIP(ctx);
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes) {
    SCOPED_TRACE(test::trace("vulkan", seed, std::string(to_string(t)) + " 301x199"));
    const int w = 301, h = 199;
    const HostImage img = test::spotty_image(t, w, h, rng);
    HostImage mask(PixelType::u8, w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) mask.at<std::uint8_t>(x, y) = y > h / 5 ? 1 : 0;  // a "horizon"
    PipelineConfig cfg;
    cfg.width = w;
    cfg.height = h;
    cfg.type = t;
    cfg.select.max_count = 25;
    FramePipeline pipe = ctx.make_pipeline(cfg);
    const Image dmask = ctx.upload(mask);
    const FrameResult r = pipe.run(img, &dmask);
    HostImage b(t, w, h), d(t, w, h);
    reference::morph(img.view(), b.view(), d.view(), cfg.morph.w);
    const ConstImageView mv = mask.view();
    std::vector<Candidate> expect;
    for (Polarity pol : {Polarity::bright, Polarity::dark})
      for (const auto& c : reference::select(pol == Polarity::bright ? b.view() : d.view(), &mv,
                                             detail::make_select_args(t, cfg.select)))
        expect.push_back({c.x, c.y, c.response / pixel_scale(t), pol});
    ASSERT_FALSE(expect.empty());
    EXPECT_EQ(r.candidates, expect);
    ASSERT_EQ(r.fits.size(), r.candidates.size());
    const auto fits = ctx.fit(ctx.upload(img), std::span<const Candidate>(r.candidates), ctx.make_fit_plan(cfg.fit));
    for (std::size_t i = 0; i < fits.size(); ++i) {
      EXPECT_EQ(r.fits[i].x, r.candidates[i].x);
      EXPECT_EQ(r.fits[i].descriptor, fits[i].descriptor) << i;
      EXPECT_EQ(r.fits[i].sse, fits[i].sse) << i;
    }
    // Nothing grows from frame to frame.
    const std::size_t held = ctx.memory_stats().current;
    pipe.run(img, &dmask);
    EXPECT_EQ(ctx.memory_stats().current, held);
  }
  EXPECT_EQ(messages(), 0u);
}

// 16 MP u8: <= 3 bytes per pixel beyond the input, and the candidates of the kernel calls.
TEST(VulkanPipeline, SixteenMegapixelBudget) {
  VULKAN_OR_SKIP(ctx);
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("vulkan", seed, "u8 4096x4096"));
  std::mt19937_64 rng(seed);
  const HostImage img = test::spotty_image(PixelType::u8, 4096, 4096, rng);
  PipelineConfig cfg;
  cfg.width = cfg.height = 4096;
  FramePipeline pipe = ctx.make_pipeline(cfg);
  EXPECT_LE(pipe.device_bytes_beyond_input(), 3u * 4096 * 4096);
  const FrameResult r = pipe.run(img);
  const MorphMaps maps = ctx.morph(ctx.upload(img), cfg.morph);
  auto expect = ctx.select(maps.bright, Polarity::bright, cfg.select);
  const auto dark = ctx.select(maps.dark, Polarity::dark, cfg.select);
  expect.insert(expect.end(), dark.begin(), dark.end());
  EXPECT_EQ(r.candidates, expect);
  EXPECT_EQ(r.fits.size(), r.candidates.size());
  std::printf(
      "[ vulkan  ] pipeline u8 16 MP: %zu candidates, total %.0f ms (upload %.0f, K1+K2 %.0f, order %.0f, K3 %.0f)\n",
      r.candidates.size(), r.times.total_ms, r.times.upload_ms, r.times.morph_ms, r.times.select_ms, r.times.fit_ms);
  EXPECT_EQ(messages(), 0u);
}

// FrameStream double-buffers (two sets of frame buffers, a fence each): frame N+1's upload
// and recording overlap frame N's K1 + K2 on the device. A long stream of different frames
// gives exactly what run() gives frame by frame, in order, also with a run() in the middle;
// device memory is flat once both sets exist (the second is made on the second frame).
TEST(VulkanPipeline, StreamEqualsRunAndMemoryIsFlat) {
  VULKAN_OR_SKIP(ctx);
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("vulkan", seed, "u16 173x101 x 16 frames"));
  std::mt19937_64 rng(seed);
  const int w = 173, h = 101, n = 16;
  std::vector<HostImage> frames;
  for (int i = 0; i < n; ++i) frames.push_back(test::spotty_image(PixelType::u16, w, h, rng));
  PipelineConfig cfg;
  cfg.width = w;
  cfg.height = h;
  cfg.type = PixelType::u16;
  cfg.select.threshold = 0.02;
  HostImage mask(PixelType::u8, w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) mask.at<std::uint8_t>(x, y) = y > 9;
  const Image dmask = ctx.upload(mask);
  FramePipeline ref = ctx.make_pipeline(cfg);
  std::vector<FrameResult> expect;
  for (const auto& f : frames) expect.push_back(ref.run(f, &dmask));

  FramePipeline pipe = ctx.make_pipeline(cfg);
  std::vector<std::future<FrameResult>> got;
  std::size_t held = 0;
  {
    FrameStream stream(pipe, &dmask);
    for (int i = 0; i < n; ++i) {
      got.push_back(stream.submit(frames[i]));
      if (i == 1) held = ctx.memory_stats().current;
      if (i > 1) {
        EXPECT_EQ(ctx.memory_stats().current, held) << "frame " << i;
      }
      if (i == n / 2) {  // a run() between stream frames completes those first and stays right
        const FrameResult mid = pipe.run(frames[0], &dmask);
        EXPECT_EQ(mid.candidates, expect[0].candidates);
      }
    }
    stream.finish();
  }
  EXPECT_EQ(ctx.memory_stats().current, held);
  std::size_t total = 0;
  for (int i = 0; i < n; ++i) {
    const FrameResult r = got[i].get();
    EXPECT_EQ(r.candidates, expect[i].candidates) << "frame " << i;
    ASSERT_EQ(r.fits.size(), expect[i].fits.size()) << "frame " << i;
    for (std::size_t k = 0; k < r.fits.size(); ++k) {
      EXPECT_EQ(r.fits[k].descriptor, expect[i].fits[k].descriptor) << "frame " << i << " fit " << k;
      EXPECT_EQ(r.fits[k].sse, expect[i].fits[k].sse) << "frame " << i << " fit " << k;
    }
    total += r.candidates.size();
  }
  EXPECT_GT(total, 0u);
  // Two in flight, waiting on the oldest before the next submit (the benchmark's pattern):
  // a future completes when waited on, not only when a later submit needs its slot.
  {
    FrameStream stream(pipe, &dmask);
    std::deque<std::future<FrameResult>> inflight;
    int done = 0;
    for (int i = 0; i < n; ++i) {
      inflight.push_back(stream.submit(frames[i]));
      if (inflight.size() == 2) {
        EXPECT_EQ(inflight.front().get().candidates, expect[done].candidates) << "frame " << done;
        inflight.pop_front();
        ++done;
      }
    }
    while (!inflight.empty()) {
      EXPECT_EQ(inflight.front().get().candidates, expect[done].candidates) << "frame " << done;
      inflight.pop_front();
      ++done;
    }
  }
  EXPECT_EQ(ctx.memory_stats().current, held);
  EXPECT_EQ(messages(), 0u);
}

// A stream dropped with frames in flight waits for them; nothing leaks.
TEST(VulkanPipeline, StreamDroppedInFlight) {
  if (!vulkan_built()) GTEST_SKIP() << "the vulkan backend is not built";
  const std::size_t before = messages();
  {
    DAA_OPEN_OR_SKIP(ctx, "vulkan");
    PipelineConfig cfg;
    cfg.width = 64;
    cfg.height = 48;
    FramePipeline pipe = ctx.make_pipeline(cfg);
    const HostImage f(PixelType::u8, 64, 48);
    FrameStream stream(pipe);
    auto a = stream.submit(f), b = stream.submit(f), c = stream.submit(f);
    EXPECT_TRUE(a.get().candidates.empty());
  }
  EXPECT_EQ(messages(), before);
}

// A pipeline that outlives its context's handle releases its buffers before the device.
TEST(VulkanPipeline, OutlivesContextHandle) {
  if (!vulkan_built()) GTEST_SKIP() << "the vulkan backend is not built";
  const std::size_t before = messages();
  FramePipeline pipe;
  {
    DAA_OPEN_OR_SKIP(ctx, "vulkan");
    PipelineConfig cfg;
    cfg.width = 40;
    cfg.height = 30;
    pipe = ctx.make_pipeline(cfg);
  }
  pipe.run(HostImage(PixelType::u8, 40, 30));
  pipe = FramePipeline();
  EXPECT_EQ(messages(), before);
}

// ---------------------------------------------------------------- K4 schedules

// SPEC K4 read literally, in float64 (independent of the reference backend's code).
void flow_f64(const HostImage& i1, const HostImage& i2, const FlowParams& p, std::vector<double>& u,
              std::vector<double>& v) {
  const int W = i1.width(), H = i1.height();
  auto E = [&](const HostImage& im, int x, int y) { return reference::intensity_clamped(im.view(), x, y); };
  std::vector<double> Ix(W * H), Iy(W * H), It(W * H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double a00 = E(i1, x, y), a10 = E(i1, x + 1, y), a01 = E(i1, x, y + 1), a11 = E(i1, x + 1, y + 1);
      const double b00 = E(i2, x, y), b10 = E(i2, x + 1, y), b01 = E(i2, x, y + 1), b11 = E(i2, x + 1, y + 1);
      Ix[y * W + x] = 0.25 * (a10 - a00 + a11 - a01 + b10 - b00 + b11 - b01);
      Iy[y * W + x] = 0.25 * (a01 - a00 + a11 - a10 + b01 - b00 + b11 - b10);
      It[y * W + x] = 0.25 * (b00 - a00 + b10 - a10 + b01 - a01 + b11 - a11);
    }
  u.assign(W * H, 0.0);
  v.assign(W * H, 0.0);
  const double a2 = p.alpha * p.alpha;
  auto at = [&](const std::vector<double>& f, int x, int y) {
    return f[std::clamp(y, 0, H - 1) * W + std::clamp(x, 0, W - 1)];
  };
  auto mean = [&](const std::vector<double>& f, int x, int y) {
    return (at(f, x - 1, y) + at(f, x + 1, y) + at(f, x, y - 1) + at(f, x, y + 1)) / 6.0 +
           (at(f, x - 1, y - 1) + at(f, x + 1, y - 1) + at(f, x - 1, y + 1) + at(f, x + 1, y + 1)) / 12.0;
  };
  auto update = [&](const std::vector<double>& su, const std::vector<double>& sv, int x, int y, double& nu,
                    double& nv) {
    const double ub = mean(su, x, y), vb = mean(sv, x, y), gx = Ix[y * W + x], gy = Iy[y * W + x];
    const double t = (gx * ub + gy * vb + It[y * W + x]) / (a2 + gx * gx + gy * gy);
    nu = ub - gx * t;
    nv = vb - gy * t;
  };
  const double omega = p.variant == FlowVariant::sor ? p.omega : 1.0;
  for (int it = 0; it < p.iterations; ++it) {
    if (p.variant == FlowVariant::jacobi) {
      std::vector<double> nu(W * H), nv(W * H);
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) update(u, v, x, y, nu[y * W + x], nv[y * W + x]);
      u.swap(nu);
      v.swap(nv);
    } else {
      for (int c = 0; c < 4; ++c)
        for (int y = c >> 1; y < H; y += 2)
          for (int x = c & 1; x < W; x += 2) {
            double gu, gv;
            update(u, v, x, y, gu, gv);
            u[y * W + x] = (1 - omega) * u[y * W + x] + omega * gu;
            v[y * W + x] = (1 - omega) * v[y * W + x] + omega * gv;
          }
    }
  }
}

// K4 on the `path` variant (plain, fused), on a context opened once per path.
HostImage run_flow(const HostImage& a, const HostImage& b, const FlowParams& p, const char* path, HostImage* v_out,
                   double* ms = nullptr) {
  static std::map<std::string, Context> contexts;
  auto it = contexts.find(path);
  if (it == contexts.end()) it = contexts.emplace(path, test::open(std::string("vulkan,k4=") + path)).first;
  Context& ctx = it->second;
  const Image da = ctx.upload(a), db = ctx.upload(b);
  const auto t0 = std::chrono::steady_clock::now();
  const FlowResult r = ctx.horn_schunck(da, db, p);
  const HostImage u = ctx.download(r.u);
  if (ms) *ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (v_out) *v_out = ctx.download(r.v);
  return u;
}

double max_abs_diff(const HostImage& a, const HostImage& b) {
  double m = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) m = std::max(m, std::abs(double(a.at<float>(x, y)) - b.at<float>(x, y)));
  return m;
}

// Tolerance, from the arithmetic: each update is a handful of float32 operations on values
// of magnitude <= max(1, |u|); its rounding error is a few ulp (eps = 2^-24) and the
// Horn-Schunck step is a contraction (ū is a convex average, the correction shrinks it), so
// errors do not grow beyond their sum over N sweeps. The term Ix * t adds at most
// |It| |Ix| / (α² + Ix²) <= 1 / (2α) = 25 ulp per sweep at α = 0.02. Budget: 64 eps per
// sweep per unit magnitude. Fused and plain run the same operations in the same order, so
// they differ only where the compiler contracts a multiply-add differently: the same bound
// covers them.
double flow_tolerance(int iterations, double magnitude) {
  return iterations * 64.0 * 0x1p-24 * std::max(1.0, magnitude);
}

TEST(VulkanFlow, FusedEqualsPlainEqualsFloat64) {
  VULKAN_OR_SKIP(ctx);
  (void)ctx;  // opened only to skip where Vulkan cannot run
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  std::vector<std::pair<int, int>> sizes = test::odd_sizes();
  sizes.push_back({97, 71});  // several fused tiles with partial ones at the edge
  for (FlowVariant var : {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor})
    for (auto [w, h] : sizes)
      for (PixelType t : {PixelType::u8, PixelType::f32}) {
        if (w * h > 5000 && t == PixelType::f32) continue;  // lean: the large sizes once per variant
        SCOPED_TRACE(test::trace(
            "vulkan", seed,
            std::string(to_string(var)) + " " + to_string(t) + " " + std::to_string(w) + "x" + std::to_string(h)));
        const HostImage a = test::spotty_image(t, w, h, rng);
        HostImage b(t, w, h);
        // The second frame: the first shifted by one pixel right (a known motion).
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x) {
            const int sx = std::max(0, x - 1);
            if (t == PixelType::u8)
              b.at<std::uint8_t>(x, y) = a.at<std::uint8_t>(sx, y);
            else
              b.at<float>(x, y) = a.at<float>(sx, y);
          }
        FlowParams p;
        p.variant = var;
        p.alpha = 0.05;
        p.omega = 1.6;
        p.iterations = 11;  // not a multiple of any fusion depth
        HostImage fv, pv;
        const HostImage fu = run_flow(a, b, p, "fused", &fv);
        const HostImage pu = run_flow(a, b, p, "plain", &pv);
        std::vector<double> ru, rv;
        flow_f64(a, b, p, ru, rv);
        double mag = 0, err = 0;
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x) {
            mag = std::max({mag, std::abs(ru[y * w + x]), std::abs(rv[y * w + x])});
            err = std::max({err, std::abs(fu.at<float>(x, y) - ru[y * w + x]),
                            std::abs(fv.at<float>(x, y) - rv[y * w + x]), std::abs(pu.at<float>(x, y) - ru[y * w + x]),
                            std::abs(pv.at<float>(x, y) - rv[y * w + x])});
          }
        const double tol = flow_tolerance(p.iterations, mag);
        EXPECT_LE(max_abs_diff(fu, pu), tol);
        EXPECT_LE(max_abs_diff(fv, pv), tol);
        EXPECT_LE(err, tol) << "max |u|,|v| = " << mag;
      }
  EXPECT_EQ(messages(), 0u);
}

TEST(VulkanFlow, MagnitudeAndMask) {
  VULKAN_OR_SKIP(ctx);
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("vulkan", seed));
  std::mt19937_64 rng(seed);
  const int w = 45, h = 23;
  const HostImage a = test::random_image(PixelType::u8, w, h, rng), b = test::random_image(PixelType::u8, w, h, rng);
  FlowParams p;
  p.iterations = 5;
  p.want_magnitude = p.want_mask = true;
  p.tau = 0.01;
  const FlowResult r = ctx.horn_schunck(ctx.upload(a), ctx.upload(b), p);
  const HostImage u = ctx.download(r.u), v = ctx.download(r.v), m = ctx.download(r.magnitude), k = ctx.download(r.mask);
  int set = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float m2 = u.at<float>(x, y) * u.at<float>(x, y) + v.at<float>(x, y) * v.at<float>(x, y);
      EXPECT_EQ(m.at<float>(x, y), m2) << x << "," << y;
      EXPECT_EQ(k.at<std::uint8_t>(x, y), m2 > p.tau ? 255 : 0) << x << "," << y;
      set += k.at<std::uint8_t>(x, y) != 0;
    }
  EXPECT_GT(set, 0);
  EXPECT_EQ(messages(), 0u);
}

// 16 MP once: fused against plain (the float64 check above covers the arithmetic).
TEST(VulkanFlow, SixteenMegapixelFusedEqualsPlain) {
  VULKAN_OR_SKIP(ctx);
  (void)ctx;  // opened only to skip where Vulkan cannot run
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("vulkan", seed, "u8 4096x4096 jacobi"));
  std::mt19937_64 rng(seed);
  const HostImage a = test::spotty_image(PixelType::u8, 4096, 4096, rng),
                  b = test::spotty_image(PixelType::u8, 4096, 4096, rng);
  FlowParams p;
  p.variant = FlowVariant::jacobi;
  p.iterations = 4;  // lean: one fused dispatch (halo 4) against four plain sweeps
  double fms = 0, pms = 0;
  const HostImage fu = run_flow(a, b, p, "fused", nullptr, &fms);
  const HostImage pu = run_flow(a, b, p, "plain", nullptr, &pms);
  double mag = 0;
  for (int y = 0; y < 4096; ++y)
    for (int x = 0; x < 4096; ++x) mag = std::max(mag, double(std::abs(pu.at<float>(x, y))));
  EXPECT_LE(max_abs_diff(fu, pu), flow_tolerance(p.iterations, mag));
  std::printf("[ vulkan  ] K4 jacobi 16 MP x %d: fused %.0f ms, plain %.0f ms\n", p.iterations, fms, pms);
  EXPECT_EQ(messages(), 0u);
}

}  // namespace
}  // namespace daa
