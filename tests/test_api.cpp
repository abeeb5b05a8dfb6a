// Host API: backend registry, contexts, images, and the errors bad input must give.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>
#include <tuple>

#include "backends/reference/reference.h"
#include "harness.h"

namespace daa {
namespace {

template <class F>
void expect_error(F&& f, ErrorCategory category, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no daa::Error thrown (expected one mentioning '" << needle << "')";
  } catch (const Error& e) {
    EXPECT_EQ(e.category(), category) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "message: " << e.what();
  }
}

TEST(Registry, ListsReferenceAvailable) {
  const auto backends = list_backends();
  ASSERT_FALSE(backends.empty());
  EXPECT_EQ(backends[0].name, "reference");
  EXPECT_TRUE(backends[0].available);
  EXPECT_FALSE(backends[0].devices.empty());
  for (const auto& b : backends) {
    if (!b.available) {
      EXPECT_FALSE(b.reason.empty()) << b.name << " unavailable without a reason";
    }
  }
}

TEST(Registry, RequiredBackendsAreBuiltAndAvailable) {
  // The backend-parameterised suites only see what the registry lists: a backend in
  // DAA_REQUIRE_BACKENDS that was not built at all (its SDK missing at configure time) would
  // pass CI silently without this check.
  const auto backends = list_backends();
  for (const std::string& name : test::required_backends()) {
    const auto it = std::find_if(backends.begin(), backends.end(), [&](const auto& b) { return b.name == name; });
    if (it == backends.end()) {
      ADD_FAILURE() << "backend '" << name << "' is listed in DAA_REQUIRE_BACKENDS but this build does not have it";
      continue;
    }
    EXPECT_TRUE(it->available) << "backend '" << name << "' is required but unavailable: " << it->reason;
  }
}

TEST(Registry, OpenByNameAndErrors) {
  Context ctx = Context::open("reference");
  EXPECT_EQ(ctx.backend_name(), "reference");
  expect_error([] { Context::open("no-such-backend"); }, ErrorCategory::invalid_argument, "no-such-backend");
  expect_error([] { Context::open("reference:7"); }, ErrorCategory::invalid_argument, "'7'");
}

TEST(Registry, AutoHonoursEnvironment) {
  ::setenv("DAA_BACKEND", "reference", 1);
  EXPECT_EQ(Context::open("auto").backend_name(), "reference");
  EXPECT_EQ(Context::open().backend_name(), "reference");
  ::setenv("DAA_BACKEND", "nonexistent", 1);
  expect_error([] { Context::open(); }, ErrorCategory::invalid_argument, "nonexistent");
  ::unsetenv("DAA_BACKEND");
  EXPECT_NO_THROW(Context::open("auto"));
}

TEST(Images, UploadDownloadWithStride) {
  Context ctx = Context::open("reference");
  std::vector<std::uint16_t> host(7 * 5, 0);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 4; ++x) host[y * 7 + x] = static_cast<std::uint16_t>(100 * y + x);
  const Image img = ctx.upload(ConstImageView(host.data(), PixelType::u16, 4, 5, 7));
  EXPECT_EQ(img.width(), 4);
  EXPECT_EQ(img.height(), 5);
  std::vector<std::uint16_t> back(9 * 5, 0xFFFF);
  ctx.download(img, ImageView(back.data(), PixelType::u16, 4, 5, 9));
  for (int y = 0; y < 5; ++y) {
    for (int x = 0; x < 4; ++x) EXPECT_EQ(back[y * 9 + x], 100 * y + x);
    for (int x = 4; x < 9; ++x) EXPECT_EQ(back[y * 9 + x], 0xFFFF) << "download wrote past the row";
  }
}

TEST(Images, BadViewsAreNamed) {
  Context ctx = Context::open("reference");
  std::vector<float> data(16, 0.0f);
  expect_error([&] { ctx.upload(ConstImageView(data.data(), PixelType::f32, 0, 4)); }, ErrorCategory::invalid_argument,
               "src.width = 0");
  expect_error([&] { ctx.upload(ConstImageView(data.data(), PixelType::f32, 4, -2)); }, ErrorCategory::invalid_argument,
               "src.height = -2");
  expect_error([&] { ctx.upload(ConstImageView(data.data(), PixelType::f32, 4, 4, 3)); },
               ErrorCategory::invalid_argument, "stride = 3");
  expect_error([&] { ctx.upload(ConstImageView(nullptr, PixelType::f32, 4, 4)); }, ErrorCategory::invalid_argument,
               "data is null");
  expect_error([&] { ctx.upload(ConstImageView(data.data(), static_cast<PixelType>(9), 4, 4)); },
               ErrorCategory::invalid_argument, "type = 9");
  data[6] = std::nanf("");
  expect_error([&] { ctx.upload(ConstImageView(data.data(), PixelType::f32, 4, 4)); }, ErrorCategory::invalid_argument,
               "(2, 1)");
  data[6] = INFINITY;
  expect_error([&] { ctx.upload(ConstImageView(data.data(), PixelType::f32, 4, 4)); }, ErrorCategory::invalid_argument,
               "not finite");
}

TEST(Images, AnotherContextsImageIsRejected) {
  Context a = Context::open("reference"), b = Context::open("reference");
  HostImage h(PixelType::u8, 8, 8);
  const Image img = a.upload(h);
  expect_error([&] { b.morph(img); }, ErrorCategory::invalid_argument, "another context");
  expect_error([&] { b.download(img); }, ErrorCategory::invalid_argument, "another context");
  expect_error([&] { a.morph(Image{}); }, ErrorCategory::invalid_argument, "empty image");
}

TEST(Params, OutOfRangeArgumentsAreNamed) {
  Context ctx = Context::open("reference");
  HostImage h(PixelType::u8, 16, 16);
  const Image img = ctx.upload(h);
  expect_error([&] { ctx.morph(img, MorphParams{0}); }, ErrorCategory::invalid_argument, "w = 0 is outside [1, 64]");
  expect_error([&] { ctx.morph(img, MorphParams{65}); }, ErrorCategory::invalid_argument, "w = 65");
  SelectParams sp;
  sp.radius = 0;
  expect_error([&] { ctx.select(img, Polarity::bright, sp); }, ErrorCategory::invalid_argument, "radius = 0");
  sp = {};
  sp.threshold = NAN;
  expect_error([&] { ctx.select(img, Polarity::bright, sp); }, ErrorCategory::invalid_argument, "threshold");
  HostImage wrong(PixelType::u8, 15, 16);
  const Image wrong_mask = ctx.upload(wrong);
  expect_error([&] { ctx.select(img, Polarity::bright, {}, &wrong_mask); }, ErrorCategory::invalid_argument, "mask");

  FitParams fp;
  fp.r = 33;
  expect_error([&] { ctx.make_fit_plan(fp); }, ErrorCategory::invalid_argument, "r = 33 is outside [1, 32]");
  fp = {};
  fp.sigma_step = 0;
  expect_error([&] { ctx.make_fit_plan(fp); }, ErrorCategory::invalid_argument, "sigma_step");
  fp = {};
  fp.sigma_count = 0;
  expect_error([&] { ctx.make_fit_plan(fp); }, ErrorCategory::invalid_argument, "sigma_count = 0");
  std::vector<Point> outside{{3, 3}, {16, 2}};
  expect_error([&] { ctx.fit(img, outside); }, ErrorCategory::invalid_argument, "at[1] = (16, 2) is outside");

  FlowParams flow;
  flow.alpha = 0;
  expect_error([&] { ctx.horn_schunck(img, img, flow); }, ErrorCategory::invalid_argument, "alpha = 0");
  flow = {};
  flow.alpha = INFINITY;
  expect_error([&] { ctx.horn_schunck(img, img, flow); }, ErrorCategory::invalid_argument, "alpha = inf");
  flow = {};
  flow.iterations = -1;
  expect_error([&] { ctx.horn_schunck(img, img, flow); }, ErrorCategory::invalid_argument, "iterations = -1");
  flow = {};
  flow.variant = FlowVariant::sor;
  flow.omega = 2.0;
  expect_error([&] { ctx.horn_schunck(img, img, flow); }, ErrorCategory::invalid_argument,
               "omega = 2 is outside (0, 2)");
  const Image other = ctx.upload(wrong);
  expect_error([&] { ctx.horn_schunck(img, other, {}); }, ErrorCategory::invalid_argument, "i2 is u8 15x16");
  expect_error([] { parse_flow_variant("red_black"); }, ErrorCategory::invalid_argument, "red_black");
}

TEST(Pipeline, RejectsWrongFrames) {
  Context ctx = Context::open("reference");
  PipelineConfig cfg;
  cfg.width = 32;
  cfg.height = 24;
  FramePipeline pipe = ctx.make_pipeline(cfg);
  HostImage wrong(PixelType::u8, 31, 24);
  expect_error([&] { pipe.run(wrong); }, ErrorCategory::invalid_argument, "planned for u8 32x24");
  cfg.bright = cfg.dark = false;
  expect_error([&] { ctx.make_pipeline(cfg); }, ErrorCategory::invalid_argument, "bright and dark");
  expect_error([] { FramePipeline().run(HostImage(PixelType::u8, 2, 2)); }, ErrorCategory::invalid_argument, "empty");
}

}  // namespace
}  // namespace daa

namespace daa {
namespace {

TEST(Memory, CountsImagesAndReturnsToZero) {
  Context ctx = Context::open("reference");
  EXPECT_EQ(ctx.memory_stats().current, 0u);
  {
    const Image a = ctx.create_image(PixelType::f32, 100, 10);
    EXPECT_EQ(ctx.memory_stats().current, 4000u);
    const Image b = ctx.create_image(PixelType::u8, 100, 10);
    EXPECT_EQ(ctx.memory_stats().current, 5000u);
  }
  EXPECT_EQ(ctx.memory_stats().current, 0u);
  EXPECT_EQ(ctx.memory_stats().peak, 5000u);
  ctx.reset_peak_memory();
  EXPECT_EQ(ctx.memory_stats().peak, 0u);
}

// The K1 -> K2 -> K3 pipeline holds at most 3 bytes per pixel beyond the input for u8,
// and nothing grows from frame to frame.
TEST(Memory, PipelineBudgetAndNoGrowth) {
  Context ctx = Context::open("reference");
  PipelineConfig cfg;
  cfg.width = 301;
  cfg.height = 203;
  FramePipeline pipe = ctx.make_pipeline(cfg);
  EXPECT_LE(pipe.device_bytes_beyond_input(), 3u * 301 * 203);
  HostImage frame(PixelType::u8, 301, 203);
  pipe.run(frame);
  const std::size_t after_first = ctx.memory_stats().current;
  for (int i = 0; i < 5; ++i) pipe.run(frame);
  EXPECT_EQ(ctx.memory_stats().current, after_first);
}

}  // namespace
}  // namespace daa

namespace daa {
namespace {

// The stage times are consecutive laps: upload + morph + select + fit + merge == total, for
// a single frame and a stream, on every backend, banded or not; and the total fits inside
// the caller's own wall time of the call.
class PipelineBackend : public ::testing::TestWithParam<std::string> {};

TEST_P(PipelineBackend, StageTimesAddUpToTheTotal) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace(GetParam(), seed));
  std::mt19937_64 rng(seed);
  PipelineConfig cfg;
  cfg.width = 157;
  cfg.height = 91;
  cfg.select.threshold = 0.05;
  cfg.fit.refine = 2;  // the host's refinement is part of the fit stage
  FramePipeline pipe = ctx.make_pipeline(cfg);
  const HostImage frame = test::spotty_image(PixelType::u8, cfg.width, cfg.height, rng);
  auto check = [](const StageTimes& t, const char* what) {
    const double sum = t.upload_ms + t.morph_ms + t.select_ms + t.fit_ms + t.merge_ms;
    EXPECT_NEAR(sum, t.total_ms, 1e-9 * std::max(1.0, t.total_ms)) << what;
    for (double ms : {t.upload_ms, t.morph_ms, t.select_ms, t.fit_ms, t.merge_ms}) EXPECT_GE(ms, 0.0) << what;
  };
  const auto t0 = std::chrono::steady_clock::now();
  const FrameResult r = pipe.run(frame);
  const double wall = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_FALSE(r.fits.empty());
  check(r.times, "run");
  EXPECT_LE(r.times.total_ms, wall);
  FrameStream stream(pipe);
  auto a = stream.submit(frame), b = stream.submit(frame);
  stream.finish();
  check(a.get().times, "stream frame 0");
  check(b.get().times, "stream frame 1");
}

// The reference's K1 + K2 of `frame` as the pipeline lists them: bright first, then dark.
std::vector<Candidate> kernels_of(const HostImage& frame, const PipelineConfig& cfg) {
  HostImage b(cfg.type, cfg.width, cfg.height), d(cfg.type, cfg.width, cfg.height);
  reference::morph(frame.view(), b.view(), d.view(), cfg.morph.w);
  const auto args = detail::make_select_args(cfg.type, cfg.select);
  std::vector<Candidate> want;
  for (Polarity pol : {Polarity::bright, Polarity::dark})
    for (const auto& c : reference::select((pol == Polarity::bright ? b : d).view(), nullptr, args))
      want.push_back(Candidate{c.x, c.y, c.response / pixel_scale(cfg.type), pol});
  return want;
}

// Each frame's candidates are exactly K1 + K2's over a stream whose frames change from
// dense to sparse and back: the pipeline tries a threshold raised towards the last frame's
// n-th response and must fall back to T when the new frame has fewer than n candidates above
// it (the same spots at a quarter or 0.6 of the amplitude: n candidates above T, few or none
// above the raised threshold), a flat frame, a single spot. Every pixel type, odd sizes;
// run() and a FrameStream.
TEST_P(PipelineBackend, CandidatesAreTheKernelsOverAChangingStream) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> amplitude(0.1, 0.4);
  for (const auto& [type, w, h] : std::vector<std::tuple<PixelType, int, int>>{
           {PixelType::u8, 157, 91}, {PixelType::u16, 131, 67}, {PixelType::f32, 101, 53}, {PixelType::u8, 41, 1}}) {
    SCOPED_TRACE(test::trace(GetParam(), seed,
                             std::string(to_string(type)) + " " + std::to_string(w) + "x" + std::to_string(h)));
    PipelineConfig cfg;
    cfg.width = w;
    cfg.height = h;
    cfg.type = type;
    cfg.select.threshold = 0.01;
    cfg.select.max_count = 3 + static_cast<int>(rng() % 8);
    // Single-pixel spots 12 px apart (outside each other's 15 x 15 window), bright and dark
    // in turn, on a flat 0.5: each spot is one candidate of response its amplitude.
    std::vector<std::tuple<int, int, double>> spots;
    for (int y = 6; y < h; y += 12)
      for (int x = 6; x < w; x += 12) spots.emplace_back(x, y, ((x + y) / 12 % 2 ? -1 : 1) * amplitude(rng));
    auto frame_of = [&](double gain, std::size_t count) {
      HostImage im(type, w, h);
      auto set = [&](int x, int y, double v) {
        if (type == PixelType::u8)
          im.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::lround(v * 255));
        else if (type == PixelType::u16)
          im.at<std::uint16_t>(x, y) = static_cast<std::uint16_t>(std::lround(v * 65535));
        else
          im.at<float>(x, y) = static_cast<float>(v);
      };
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) set(x, y, 0.5);
      for (std::size_t k = 0; k < std::min(count, spots.size()); ++k) {
        const auto& [x, y, a] = spots[k];
        set(x, y, 0.5 + gain * a);
      }
      return im;
    };
    const HostImage dense = frame_of(1, spots.size()), faint = frame_of(0.25, spots.size()),
                    fainter = frame_of(0.6, spots.size()), flat = frame_of(1, 0), one = frame_of(1, 1);
    const std::vector<const HostImage*> frames = {&dense, &dense, &faint, &dense, &fainter, &flat,
                                                  &dense, &one,   &dense, &faint, &faint};
    FramePipeline pipe = ctx.make_pipeline(cfg);
    std::vector<std::vector<Candidate>> want;
    for (const HostImage* f : frames) want.push_back(kernels_of(*f, cfg));
    if (h > 1) {
      ASSERT_EQ(want[0].size(), 2u * cfg.select.max_count) << "the dense frame must fill both lists";
      ASSERT_EQ(want[2].size(), want[0].size()) << "so must the faint one, below the raised threshold";
    }
    for (std::size_t k = 0; k < frames.size(); ++k)
      EXPECT_EQ(pipe.run(frames[k]->view()).candidates, want[k]) << "run, frame " << k;
    FrameStream stream(pipe);
    std::vector<std::future<FrameResult>> futures;
    for (const HostImage* f : frames) futures.push_back(stream.submit(*f));
    stream.finish();
    for (std::size_t k = 0; k < frames.size(); ++k)
      EXPECT_EQ(futures[k].get().candidates, want[k]) << "stream, frame " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, PipelineBackend, ::testing::ValuesIn(test::all_backends()), test::backend_test_name);

// A stream returns every frame's result, in order, equal to running the frames one by one.
TEST(Pipeline, StreamMatchesRunInOrder) {
  Context ctx = Context::open("reference");
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed));
  std::mt19937_64 rng(seed);
  PipelineConfig cfg;
  cfg.width = 97;
  cfg.height = 61;
  cfg.select.threshold = 0.05;
  FramePipeline pipe = ctx.make_pipeline(cfg);
  std::vector<HostImage> frames;
  for (int i = 0; i < 4; ++i) frames.push_back(test::spotty_image(PixelType::u8, 97, 61, rng));
  std::vector<std::vector<Candidate>> expected;
  for (const auto& f : frames) expected.push_back(pipe.run(f).candidates);
  FrameStream stream(pipe);
  std::vector<std::future<FrameResult>> futures;
  for (const auto& f : frames) futures.push_back(stream.submit(f));
  stream.finish();
  for (std::size_t i = 0; i < frames.size(); ++i) EXPECT_EQ(futures[i].get().candidates, expected[i]) << "frame " << i;
  EXPECT_THROW(stream.submit(HostImage(PixelType::u8, 3, 3)), Error);
}

}  // namespace
}  // namespace daa

namespace daa {
namespace {

// Images, plans and pipelines may outlive their Context: they keep the backend alive and
// release their memory into it, not into freed memory.
TEST(Lifetime, HandlesOutliveTheirContext) {
  Image img;
  FramePipeline pipe;
  FitPlan plan;
  {
    Context ctx = Context::open("reference");
    img = ctx.upload(HostImage(PixelType::u8, 16, 16));
    PipelineConfig cfg;
    cfg.width = 16;
    cfg.height = 16;
    pipe = ctx.make_pipeline(cfg);
    plan = ctx.make_fit_plan();
  }
  EXPECT_EQ(img.width(), 16);
  EXPECT_NO_THROW(pipe.run(HostImage(PixelType::u8, 16, 16)));
  img = Image{};
  pipe = FramePipeline{};
}

// A handle that is the last owner of a closed context is reassigned: it releases its old
// memory into the old backend before that backend goes (a defaulted assignment replaced
// the owner first, and the halide backend's buffers then wrote into the freed backend: heap
// corruption in CI's fault suite on halide-opencl, a use after free under ASan and
// valgrind). Each kind of handle on its own, so that it is the last owner; every backend,
// because what a buffer's release touches is the backend's own.
class LifetimeBackend : public ::testing::TestWithParam<std::string> {};

TEST_P(LifetimeBackend, HandlesReassignedAfterTheirContextCloses) {
  DAA_OPEN_OR_SKIP(probe, GetParam());  // skips where the backend cannot run
  (void)probe;
  const HostImage frame(PixelType::u8, 24, 20);
  PipelineConfig cfg;
  cfg.width = frame.width();
  cfg.height = frame.height();
  {
    SCOPED_TRACE("Image, move-assigned");
    Image img;
    {
      Context old_ctx = test::open(GetParam());
      img = old_ctx.upload(frame);
    }
    Context ctx = test::open(GetParam());
    img = ctx.upload(frame);
    EXPECT_EQ(ctx.download(img).width(), frame.width());
  }
  {
    SCOPED_TRACE("Image, copy-assigned");
    Image img;
    {
      Context old_ctx = test::open(GetParam());
      img = old_ctx.upload(frame);
    }
    const Image empty;
    img = empty;
    EXPECT_FALSE(img.valid());
  }
  {
    SCOPED_TRACE("FramePipeline");
    FramePipeline pipe;
    {
      Context old_ctx = test::open(GetParam());
      pipe = old_ctx.make_pipeline(cfg);
    }
    Context ctx = test::open(GetParam());
    pipe = ctx.make_pipeline(cfg);
    EXPECT_NO_THROW(pipe.run(frame));
  }
  {
    SCOPED_TRACE("FitPlan");
    FitPlan plan;
    {
      Context old_ctx = test::open(GetParam());
      plan = old_ctx.make_fit_plan();
    }
    plan = FitPlan{};
  }
  {
    SCOPED_TRACE("PyramidFlowPlan");
    PyramidFlowPlan plan;
    {
      Context old_ctx = test::open(GetParam());
      try {
        plan = old_ctx.make_pyramid_flow_plan(PixelType::u8, frame.width(), frame.height());
      } catch (const Error& e) {
        if (e.category() != ErrorCategory::unsupported) throw;
      }
    }
    plan = PyramidFlowPlan{};
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, LifetimeBackend, ::testing::ValuesIn(test::all_backends()), test::backend_test_name);

}  // namespace
}  // namespace daa
