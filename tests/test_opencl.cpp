// OpenCL-specific checks: device selection, the program cache, errors and limits, K4's fused
// tiles against the plain one-iteration-per-launch path, and 16 MP timings (printed).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "backends/reference/reference.h"
#include "harness.h"

#if DAA_HAS_OPENCL_BACKEND
#include "backends/opencl/opencl_runtime.h"

namespace daa {
namespace {

// Sets an environment variable for one scope and restores it.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    had_ = std::getenv(name) != nullptr;
    if (value)
      setenv(name, value, 1);
    else
      unsetenv(name);
  }
  ~ScopedEnv() {
    if (had_)
      setenv(name_, old_.c_str(), 1);
    else
      unsetenv(name_);
  }

 private:
  const char* name_;
  std::string old_;
  bool had_ = false;
};

ErrorCategory category_of(const std::function<void()>& f, std::string* message = nullptr) {
  try {
    f();
  } catch (const Error& e) {
    if (message) *message = e.what();
    return e.category();
  }
  ADD_FAILURE() << "no daa::Error thrown";
  return ErrorCategory::io;
}

TEST(OpenCL, ProbeListsDevices) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  bool found = false;
  for (const auto& b : list_backends())
    if (b.name == "opencl") {
      found = true;
      EXPECT_TRUE(b.available) << b.reason;
      ASSERT_FALSE(b.devices.empty());
      EXPECT_EQ(b.devices.front().name, opencl::enumerate_devices().front().name);
    }
  EXPECT_TRUE(found);
  EXPECT_FALSE(ctx.device().name.empty());
}

TEST(OpenCL, DeviceSelectorParsing) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  (void)ctx;  // opened only to skip where OpenCL cannot run
  const auto devices = opencl::enumerate_devices();
  Context by_index = Context::open("opencl:0");
  EXPECT_EQ(by_index.device().name, devices[0].name);
  // A substring of the name, in another case ("opencl:pthread" on PoCL).
  std::string sub = devices[0].name.substr(0, std::min<std::size_t>(7, devices[0].name.size()));
  std::transform(sub.begin(), sub.end(), sub.begin(), [](unsigned char c) { return std::toupper(c); });
  Context by_name = Context::open("opencl:" + sub);
  EXPECT_EQ(by_name.device().name.substr(0, sub.size()).size(), sub.size());
  std::string msg;
  EXPECT_EQ(category_of([&] { Context::open("opencl:" + std::to_string(devices.size())); }, &msg),
            ErrorCategory::invalid_argument);
  EXPECT_NE(msg.find("[0, " + std::to_string(devices.size() - 1) + "]"), std::string::npos) << msg;
  EXPECT_EQ(category_of([&] { Context::open("opencl:no-such-device-xyz"); }, &msg), ErrorCategory::invalid_argument);
  EXPECT_NE(msg.find(devices[0].name), std::string::npos) << msg;
}

TEST(OpenCL, ProgramCacheHitOnSecondContext) {
  DAA_OPEN_OR_SKIP(ctx0, "opencl");
  (void)ctx0;  // opened only to skip where OpenCL cannot run
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("daa-cl-cache-" + std::to_string(test::fresh_seed()))).string();
  ScopedEnv env("DAA_CACHE_DIR", dir.c_str());
  std::mt19937_64 rng(1);
  const HostImage in = test::random_image(PixelType::u16, 19, 7, rng);
  const auto before = opencl::program_cache_stats();
  {
    Context a = Context::open("opencl");
    a.morph(a.upload(in), MorphParams{4});
  }
  const auto mid = opencl::program_cache_stats();
  EXPECT_EQ(mid.source_builds, before.source_builds + 1) << "an empty cache folder must compile once";
  EXPECT_FALSE(std::filesystem::is_empty(dir + "/opencl"));
  {
    Context b = Context::open("opencl");
    const Image dev = b.upload(in);
    b.morph(dev, MorphParams{4});
    b.morph(dev, MorphParams{4});  // second call: the context's in-memory cache
  }
  const auto after = opencl::program_cache_stats();
  EXPECT_EQ(after.source_builds, mid.source_builds) << "the second context must load the binary, not compile";
  EXPECT_EQ(after.binary_loads, mid.binary_loads + 1);
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}

TEST(OpenCL, BuildFailureIsDeviceErrorWithLog) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  (void)ctx;  // opened only to skip where OpenCL cannot run
  opencl::Runtime rt(opencl::select_device(opencl::enumerate_devices(), ""));
  static const char broken[] = "__kernel void broken(__global float* a) { a[0] = undeclared_name; }";
  const opencl::EmbeddedSource src{broken, sizeof(broken) - 1, "0000000000000000", "test/broken.cl"};
  std::string msg;
  EXPECT_EQ(category_of([&] { rt.kernel(src, "", "broken"); }, &msg), ErrorCategory::device);
  EXPECT_NE(msg.find("build log"), std::string::npos) << msg;
  EXPECT_NE(msg.find("undeclared_name"), std::string::npos) << msg;
}

TEST(OpenCL, OutOfMemoryLeavesContextUsable) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  const std::size_t limit = ctx.backend().limits().max_buffer_bytes;
  EXPECT_EQ(limit, static_cast<std::size_t>(opencl::enumerate_devices().front().max_alloc));
  // 16 GiB of f32, beyond CL_DEVICE_MAX_MEM_ALLOC_SIZE here (8 GiB on PoCL).
  std::string msg;
  EXPECT_EQ(category_of([&] { ctx.backend().allocate(PixelType::f32, 1 << 16, 1 << 16); }, &msg),
            ErrorCategory::out_of_memory);
  EXPECT_NE(msg.find(std::to_string(limit)), std::string::npos) << msg;
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("opencl", seed));
  std::mt19937_64 rng(seed);
  const HostImage in = test::random_image(PixelType::u8, 31, 17, rng);
  const MorphMaps maps = ctx.morph(ctx.upload(in));
  HostImage b(in.type(), 31, 17), d(in.type(), 31, 17);
  reference::morph(in.view(), b.view(), d.view(), 2);
  EXPECT_EQ(test::bit_difference(ctx.download(maps.bright), b), "");
  EXPECT_EQ(ctx.memory_stats().current, 2u * 31 * 17);  // bright and dark; the failed buffer is not counted
}

TEST(OpenCL, AllocationLimitKnobLowersLimits) {
  DAA_OPEN_OR_SKIP(ctx0, "opencl");
  (void)ctx0;  // opened only to skip where OpenCL cannot run
  ScopedEnv env("DAA_OPENCL_MAX_ALLOC_BYTES", "4096");
  Context ctx = Context::open("opencl");
  EXPECT_EQ(ctx.backend().limits().max_buffer_bytes, 4096u);
  EXPECT_NO_THROW(ctx.create_image(PixelType::u8, 64, 64));
  EXPECT_ANY_THROW(ctx.create_image(PixelType::u8, 65, 64));
}

// ---------------------------------------------------------------- K4

// SPEC K4 in float64, written out independently of the reference (which the FlowBackend
// suite compares against): derivatives over the 2x2x2 cube, the 1/6-1/12 mean, eq. 11.
struct Flow {
  std::vector<double> u, v;
};
Flow spec_flow(const HostImage& a, const HostImage& b, const FlowParams& p) {
  const int w = a.width(), h = a.height();
  auto E = [&](const HostImage& im, int x, int y) { return reference::intensity_clamped(im.view(), x, y); };
  std::vector<double> ix(w * h), iy(w * h), it(w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int i = y * w + x;
      ix[i] = 0.25 * (E(a, x + 1, y) - E(a, x, y) + E(a, x + 1, y + 1) - E(a, x, y + 1) + E(b, x + 1, y) - E(b, x, y) +
                      E(b, x + 1, y + 1) - E(b, x, y + 1));
      iy[i] = 0.25 * (E(a, x, y + 1) - E(a, x, y) + E(a, x + 1, y + 1) - E(a, x + 1, y) + E(b, x, y + 1) - E(b, x, y) +
                      E(b, x + 1, y + 1) - E(b, x + 1, y));
      it[i] = 0.25 * (E(b, x, y) - E(a, x, y) + E(b, x + 1, y) - E(a, x + 1, y) + E(b, x, y + 1) - E(a, x, y + 1) +
                      E(b, x + 1, y + 1) - E(a, x + 1, y + 1));
    }
  Flow f{std::vector<double>(w * h, 0.0), std::vector<double>(w * h, 0.0)};
  const double a2 = p.alpha * p.alpha, om = p.variant == FlowVariant::sor ? p.omega : 1.0;
  auto at = [&](const std::vector<double>& g, int x, int y) {
    return g[std::clamp(y, 0, h - 1) * w + std::clamp(x, 0, w - 1)];
  };
  auto mean = [&](const std::vector<double>& g, int x, int y) {
    return (at(g, x - 1, y) + at(g, x + 1, y) + at(g, x, y - 1) + at(g, x, y + 1)) / 6.0 +
           (at(g, x - 1, y - 1) + at(g, x + 1, y - 1) + at(g, x - 1, y + 1) + at(g, x + 1, y + 1)) / 12.0;
  };
  auto update = [&](const std::vector<double>& su, const std::vector<double>& sv, std::vector<double>& du,
                    std::vector<double>& dv, int x, int y) {
    const int i = y * w + x;
    const double ub = mean(su, x, y), vb = mean(sv, x, y);
    const double t = (ix[i] * ub + iy[i] * vb + it[i]) / (a2 + ix[i] * ix[i] + iy[i] * iy[i]);
    du[i] = (1 - om) * su[i] + om * (ub - ix[i] * t);
    dv[i] = (1 - om) * sv[i] + om * (vb - iy[i] * t);
  };
  for (int k = 0; k < p.iterations; ++k) {
    if (p.variant == FlowVariant::jacobi) {
      Flow n = f;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) update(f.u, f.v, n.u, n.v, x, y);
      f = std::move(n);
    } else {
      for (int c = 0; c < 4; ++c)
        for (int y = c >> 1; y < h; y += 2)
          for (int x = c & 1; x < w; x += 2) update(f.u, f.v, f.u, f.v, x, y);
    }
  }
  return f;
}

HostImage run_flow(Context& ctx, const Image& a, const Image& b, const FlowParams& p, const char* fuse, HostImage* v) {
  ScopedEnv env("DAA_OPENCL_K4_FUSE", fuse);
  const FlowResult r = ctx.horn_schunck(a, b, p);
  if (v) *v = ctx.download(r.v);
  return ctx.download(r.u);
}

// Fused tiles == plain launches, bit for bit: both paths run the same float operations in the
// same order (one inline update, FP_CONTRACT off) on values the halo keeps exact. Against
// float64 SPEC: each sweep is an averaging (weights summing to 1) followed by a projection, so
// the float32 rounding of one sweep (~10 operations, 2^-24 each, on |u| <= max|u|) is not
// amplified by Jacobi or Gauss-Seidel and adds up over N sweeps: max error ~ N * 10 * 6e-8 *
// max|u|, ~2e-5 * max|u| for N = 23; derivatives from f(I) in float add ~1e-7 absolute, scaled
// by at most |I| / (alpha^2 + |I|^2) <= 1 / (2 alpha) = 25. SOR (omega 1.9) contracts slower,
// so its bound gets a factor 4. Bound used: 1e-4 * (1 + max|u|), 4e-4 for SOR.
TEST(OpenCL, HornSchunckFusedEqualsPlainAndSpec) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (FlowVariant variant : {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor})
    for (auto [w, h] : std::vector<std::pair<int, int>>{{1, 1}, {1, 37}, {53, 1}, {5, 3}, {67, 45}, {131, 70}})
      for (PixelType t : {PixelType::u8, PixelType::f32}) {
        SCOPED_TRACE(test::trace("opencl", seed, std::string(to_string(variant)) + " " + to_string(t) + " " +
                                                     std::to_string(w) + "x" + std::to_string(h)));
        const HostImage a = test::spotty_image(t, w, h, rng), b = test::spotty_image(t, w, h, rng);
        FlowParams p;
        p.variant = variant;
        p.iterations = 23;  // not a multiple of any fusion depth: a short last launch
        p.alpha = 0.05;
        p.omega = 1.9;
        const Image da = ctx.upload(a), db = ctx.upload(b);
        HostImage pv, fv, f3v;
        const HostImage pu = run_flow(ctx, da, db, p, "1", &pv);
        const char* gpu_depth = variant == FlowVariant::jacobi ? "8" : "2";  // the GPU default
        const HostImage fu = run_flow(ctx, da, db, p, gpu_depth, &fv);
        const HostImage f3u = run_flow(ctx, da, db, p, "3", &f3v);
        EXPECT_EQ(test::bit_difference(fu, pu), "");
        EXPECT_EQ(test::bit_difference(fv, pv), "");
        EXPECT_EQ(test::bit_difference(f3u, pu), "");
        EXPECT_EQ(test::bit_difference(f3v, pv), "");
        const Flow s = spec_flow(a, b, p);
        double umax = 0, err = 0;
        for (int i = 0; i < w * h; ++i) {
          umax = std::max({umax, std::abs(s.u[i]), std::abs(s.v[i])});
          err = std::max({err, std::abs(pu.at<float>(i % w, i / w) - s.u[i]),
                          std::abs(pv.at<float>(i % w, i / w) - s.v[i])});
        }
        EXPECT_LE(err, (variant == FlowVariant::sor ? 4e-4 : 1e-4) * (1 + umax)) << "max|u| " << umax;
      }
}

TEST(OpenCL, HornSchunckLexIsUnsupported) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  HostImage a(PixelType::u8, 8, 8);
  FlowParams p;
  p.variant = FlowVariant::gauss_seidel_lex;
  const Image d = ctx.upload(a);
  std::string msg;
  EXPECT_EQ(category_of([&] { ctx.horn_schunck(d, d, p); }, &msg), ErrorCategory::unsupported);
  EXPECT_NE(msg.find("gauss_seidel_lex"), std::string::npos) << msg;
}

// ---------------------------------------------------------------- frame pipeline

TEST(OpenCL, PipelineOnDeviceMatchesKernelsWithinBudget) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (auto [w, h] : std::vector<std::pair<int, int>>{{257, 131}, {1, 1}, {53, 1}}) {
    SCOPED_TRACE(test::trace("opencl", seed, "u8 " + std::to_string(w) + "x" + std::to_string(h)));
    const HostImage frame = test::spotty_image(PixelType::u8, w, h, rng);
    PipelineConfig cfg;
    cfg.width = w;
    cfg.height = h;
    cfg.type = PixelType::u8;
    cfg.select.threshold = 0.05;
    cfg.select.max_count = 40;
    const MemoryStats before = ctx.memory_stats();
    FramePipeline pipe = ctx.make_pipeline(cfg);
    EXPECT_LE(pipe.device_bytes_beyond_input(), 3u * w * h + 64) << "u8 budget: 3 bytes/pixel beyond the frame";
    const std::size_t held = ctx.memory_stats().current - before.current;
    EXPECT_LE(held, static_cast<std::size_t>(w) * h + pipe.device_bytes_beyond_input() + 4096)
        << "frame + maps + candidate list + templates";
    ctx.reset_peak_memory();
    const FrameResult r = pipe.run(frame.view());
    // Per frame only the fit buffers come and go (~100 bytes per candidate).
    EXPECT_LE(ctx.memory_stats().peak - ctx.memory_stats().current, 128u * (r.candidates.size() + 1));
    EXPECT_EQ(ctx.memory_stats().current - before.current, held) << "nothing grows from frame to frame";

    // The same candidates as the reference's K1 + K2, bright first, then dark.
    HostImage b(PixelType::u8, w, h), d(PixelType::u8, w, h);
    reference::morph(frame.view(), b.view(), d.view(), cfg.morph.w);
    const auto args = detail::make_select_args(PixelType::u8, cfg.select);
    std::vector<Candidate> want;
    for (Polarity pol : {Polarity::bright, Polarity::dark})
      for (const auto& c : reference::select((pol == Polarity::bright ? b : d).view(), nullptr, args))
        want.push_back(Candidate{c.x, c.y, c.response / 255.0, pol});
    EXPECT_EQ(r.candidates, want);
    if (w > 100) {  // the big frame carries spots; the 1-row ones may not
      EXPECT_FALSE(want.empty()) << "the spots must give candidates, or this proves little";
    }
    // The fits are the backend's own K3 on the same frame (checked against the reference by
    // the FitBackend suite): the pipeline must hand it the right frame and points.
    ASSERT_EQ(r.fits.size(), r.candidates.size());
    if (!r.candidates.empty()) {
      const auto fits = ctx.fit(ctx.upload(frame), std::span<const Candidate>(r.candidates), ctx.make_fit_plan(cfg.fit));
      for (std::size_t i = 0; i < fits.size(); ++i) {
        EXPECT_EQ(r.fits[i].x, fits[i].x);
        EXPECT_EQ(r.fits[i].y, fits[i].y);
        EXPECT_EQ(r.fits[i].descriptor, fits[i].descriptor) << i;
      }
    }
  }
}

// FrameStream on the worker thread: every future delivers what run() gives for its frame, in
// order; the frames are only read, never copied, so each stays alive until its future is ready.
TEST(OpenCL, FrameStreamAsynchronousInOrder) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("opencl", seed, "u16 97x61"));
  std::mt19937_64 rng(seed);
  PipelineConfig cfg;
  cfg.width = 97;
  cfg.height = 61;
  cfg.type = PixelType::u16;
  cfg.select.threshold = 0.05;
  FramePipeline pipe = ctx.make_pipeline(cfg);
  std::vector<HostImage> frames;
  for (int i = 0; i < 6; ++i) frames.push_back(test::spotty_image(PixelType::u16, 97, 61, rng));
  std::vector<FrameResult> expected;
  for (const auto& f : frames) expected.push_back(pipe.run(f));
  {
    FrameStream stream(pipe);
    std::vector<std::future<FrameResult>> futures;
    for (const auto& f : frames) futures.push_back(stream.submit(f));
    stream.finish();
    for (std::size_t i = 0; i < frames.size(); ++i) {
      ASSERT_EQ(futures[i].wait_for(std::chrono::seconds(0)), std::future_status::ready) << "finish() returned early";
      const FrameResult r = futures[i].get();
      EXPECT_EQ(r.candidates, expected[i].candidates) << "frame " << i;
      ASSERT_EQ(r.fits.size(), expected[i].fits.size());
      for (std::size_t k = 0; k < r.fits.size(); ++k) EXPECT_EQ(r.fits[k].descriptor, expected[i].fits[k].descriptor);
    }
    EXPECT_THROW(stream.submit(HostImage(PixelType::u16, 3, 3)), Error);
    // Frames left in flight when the stream goes are completed, not dropped mid-frame.
    for (const auto& f : frames) stream.submit(f);
  }
  EXPECT_EQ(pipe.run(frames[0]).candidates, expected[0].candidates) << "the pipeline is usable after the stream";
}

// The reference's K1 + K2 of a pipeline config, bright first, then dark.
std::vector<Candidate> reference_candidates(const HostImage& frame, const PipelineConfig& cfg, const HostImage* mask) {
  HostImage b(frame.type(), frame.width(), frame.height()), d(frame.type(), frame.width(), frame.height());
  reference::morph(frame.view(), b.view(), d.view(), cfg.morph.w);
  const auto args = detail::make_select_args(frame.type(), cfg.select);
  ConstImageView mv;
  if (mask) mv = mask->view();
  std::vector<Candidate> want;
  for (Polarity pol : {Polarity::bright, Polarity::dark})
    for (const auto& c : reference::select((pol == Polarity::bright ? b : d).view(), mask ? &mv : nullptr, args))
      want.push_back(Candidate{c.x, c.y, c.response / pixel_scale(frame.type()), pol});
  return want;
}

// Frames above the allocation limit go through row bands with halos (frame_pipeline.cpp):
// candidates identical to the reference, fits identical to the untiled pipeline's (same
// windows, same kernel), for u8 and f32, with and without a mask, top-n cut across bands.
TEST(OpenCL, PipelineTiledByAllocationLimitMatches) {
  DAA_OPEN_OR_SKIP(whole, "opencl");
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  // A mask is a device image of the frame's size, so it must fit the limit itself: masked
  // only for f32, where the u8 mask is a quarter of the frame.
  for (auto [t, with_mask] : std::vector<std::pair<PixelType, bool>>{
           {PixelType::u8, false}, {PixelType::f32, false}, {PixelType::f32, true}}) {
    {
      const int w = 257, h = 131;
      SCOPED_TRACE(test::trace("opencl", seed, std::string(to_string(t)) + (with_mask ? " masked" : "")));
      const HostImage frame = test::spotty_image(t, w, h, rng);
      HostImage mask(PixelType::u8, w, h);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) mask.at<std::uint8_t>(x, y) = (rng() % 4) ? 255 : 0;
      PipelineConfig cfg;
      cfg.width = w;
      cfg.height = h;
      cfg.type = t;
      cfg.select.threshold = 0.02;
      cfg.select.radius = 3;
      cfg.select.max_count = 25;  // fewer than the frame holds: the cut happens after the merge
      // 30 frame rows per buffer: bands of 30 - 2 * max(3 + 4, 7) = 16 core rows, 9 bands
      // (masked: 135 f32 rows' worth of bytes = the whole mask, 32 frame rows).
      const std::string limit = std::to_string(with_mask ? w * h : 30 * w * pixel_size(t));
      ScopedEnv env("DAA_OPENCL_MAX_ALLOC_BYTES", limit.c_str());
      Context tiled = Context::open("opencl");
      FramePipeline pt = tiled.make_pipeline(cfg), pw = whole.make_pipeline(cfg);
      EXPECT_LT(pt.device_bytes_beyond_input(), pw.device_bytes_beyond_input());
      Image mt, mw;
      if (with_mask) mt = tiled.upload(mask), mw = whole.upload(mask);
      const FrameResult rt = pt.run(frame.view(), with_mask ? &mt : nullptr);
      const FrameResult rw = pw.run(frame.view(), with_mask ? &mw : nullptr);
      const auto want = reference_candidates(frame, cfg, with_mask ? &mask : nullptr);
      EXPECT_EQ(want.size(), 50u) << "the frame must fill both lists for the cut to be tested";
      EXPECT_EQ(rt.candidates, want);
      EXPECT_EQ(rw.candidates, want);
      ASSERT_EQ(rt.fits.size(), rw.fits.size());
      for (std::size_t i = 0; i < rt.fits.size(); ++i) {
        EXPECT_EQ(rt.fits[i].y, rw.fits[i].y);
        EXPECT_EQ(rt.fits[i].descriptor, rw.fits[i].descriptor) << i;
      }
    }
  }
}

// ---------------------------------------------------------------- 16 MP (one per kernel) and timings

double median_ms(const std::function<void()>& f, int reps) {
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

TEST(OpenCL, SixteenMegapixelMorphTimings) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("opencl", seed, "f32 4096x4096"));
  std::mt19937_64 rng(seed);
  for (PixelType t : {PixelType::u8, PixelType::f32}) {
    const HostImage in = test::spotty_image(t, 4096, 4096, rng);
    const Image dev = ctx.upload(in);
    Image bright = ctx.create_image(t, 4096, 4096), dark = ctx.create_image(t, 4096, 4096);
    ctx.morph(dev, bright, dark);  // warm-up (program build)
    const double ms = median_ms([&] { ctx.morph(dev, bright, dark); }, 3);
    std::printf("[ opencl K1 ] %s 4096x4096 w=2 on '%s': %.1f ms (median of 3)\n", to_string(t),
                ctx.device().name.c_str(), ms);
    if (t == PixelType::f32) {  // u8 is checked bit-exact at 16 MP by MorphBackend
      HostImage b(t, 4096, 4096), d(t, 4096, 4096);
      reference::morph(in.view(), b.view(), d.view(), 2);
      EXPECT_EQ(test::bit_difference(ctx.download(bright), b), "");
      EXPECT_EQ(test::bit_difference(ctx.download(dark), d), "");
    }
  }
}

TEST(OpenCL, SixteenMegapixelFlowFusedVsPlain) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("opencl", seed, "u8 4096x4096 jacobi"));
  std::mt19937_64 rng(seed);
  const HostImage a = test::spotty_image(PixelType::u8, 4096, 4096, rng), b = test::spotty_image(PixelType::u8, 4096, 4096, rng);
  const Image da = ctx.upload(a), db = ctx.upload(b);
  for (FlowVariant variant : {FlowVariant::jacobi, FlowVariant::gauss_seidel}) {
    FlowParams p;
    p.variant = variant;
    p.iterations = 8;  // one fused launch for jacobi, four for four-colour: lean for CI
    HostImage pu, fu;
    const double plain = median_ms([&] { pu = run_flow(ctx, da, db, p, "1", nullptr); }, 1);
    const double fused =
        median_ms([&] { fu = run_flow(ctx, da, db, p, variant == FlowVariant::jacobi ? "8" : "2", nullptr); }, 1);
    const double mpi = 4096.0 * 4096.0 * p.iterations / 1e6;
    std::printf("[ opencl K4 ] %s 4096x4096 x%d: plain %.0f ms (%.0f Mpx-it/s), fused %.0f ms (%.0f Mpx-it/s)\n",
                to_string(variant), p.iterations, plain, mpi / plain * 1e3, fused, mpi / fused * 1e3);
    EXPECT_EQ(test::bit_difference(fu, pu), "") << to_string(variant);
  }
}

}  // namespace
}  // namespace daa

#else
TEST(OpenCL, NotBuilt) { GTEST_SKIP() << "built without DAA_WITH_OPENCL"; }
#endif
