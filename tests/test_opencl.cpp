// OpenCL-specific checks: device selection, the program cache, errors and limits, K4's fused
// tiles against the plain one-iteration-per-launch path, and 16 MP timings (printed).
#include <gtest/gtest.h>
#include <map>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "backends/reference/reference.h"
#include "harness.h"
#include "host/src/access.h"

#if DAA_HAS_OPENCL_BACKEND
#include "backends/opencl/launchers.h"
#include "backends/opencl/opencl_runtime.h"
#include "host/src/bands.h"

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
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("daa-cl-cache-" + std::to_string(test::fresh_seed()))).string();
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
  opencl::Runtime rt(opencl::select_device(opencl::enumerate_devices(), ""), {});
  static const char broken[] = "__kernel void broken(__global float* a) { a[0] = undeclared_name; }";
  const opencl::EmbeddedSource src{broken, sizeof(broken) - 1, "0000000000000000", "test/broken.cl"};
  std::string msg;
  EXPECT_EQ(category_of([&] { rt.kernel(src, "", "broken"); }, &msg), ErrorCategory::device);
  EXPECT_NE(msg.find("build log"), std::string::npos) << msg;
  EXPECT_NE(msg.find("undeclared_name"), std::string::npos) << msg;
}

TEST(OpenCL, OutOfMemoryLeavesContextUsable) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  const std::size_t limit = detail::backend_of(ctx).limits().max_buffer_bytes;
  // The largest image is device memory: above CL_DEVICE_MAX_MEM_ALLOC_SIZE the image is banded.
  EXPECT_EQ(limit, static_cast<std::size_t>(opencl::enumerate_devices().front().global_mem));
  // 64 GiB of f32, beyond the device's memory (21.5 GiB on this PoCL).
  std::string msg;
  EXPECT_EQ(category_of([&] { detail::backend_of(ctx).allocate(PixelType::f32, 1 << 17, 1 << 17); }, &msg),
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
  Context ctx = Context::open("opencl,max_alloc_bytes=4096");
  // Images up to the limit are one buffer; larger ones are row bands (the tiler); a row that
  // does not fit one allocation cannot be held at all.
  const Image one = ctx.create_image(PixelType::u8, 64, 64), banded = ctx.create_image(PixelType::u8, 65, 64);
  EXPECT_FALSE(opencl::cl(detail::buffer_of(one)).banded());
  EXPECT_TRUE(opencl::cl(detail::buffer_of(banded)).banded());
  EXPECT_EQ(opencl::cl(detail::buffer_of(banded)).band_rows, 4096 / 65);
  std::string msg;
  EXPECT_EQ(category_of([&] { ctx.create_image(PixelType::u8, 4097, 2); }, &msg), ErrorCategory::out_of_memory);
  EXPECT_NE(msg.find("4097 bytes"), std::string::npos) << msg;
  EXPECT_NE(msg.find("4096 bytes"), std::string::npos) << msg;
}

// ---------------------------------------------------------------- K1 paths

// The K1 kernels this device does not pick by default, forced: the local-memory tile (GPUs,
// accelerators) and the scalar register window (the fallback), bit-exact against the
// reference for every pixel type on the odd sizes (tiles of up to 32 x 8 cut everywhere), with
// ties. The default on a CPU (the 16-lane vector path) is checked by the MorphBackend suite.
// One w per type keeps the program builds (W is a build option) to six.
TEST(OpenCL, MorphForcedPathsBitExact) {
  DAA_OPEN_OR_SKIP(ctx0, "opencl");
  (void)ctx0;  // opened only to skip where OpenCL cannot run
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (const char* path : {"local", "register"}) {
    Context ctx = Context::open(std::string("opencl,k1=") + path);
    for (auto [t, mw] :
         std::vector<std::pair<PixelType, int>>{{PixelType::u8, 2}, {PixelType::u16, 1}, {PixelType::f32, 5}})
      for (auto [w, h] : test::odd_sizes()) {
        SCOPED_TRACE(test::trace("opencl", seed,
                                 std::string(path) + " " + to_string(t) + " " + std::to_string(w) + "x" +
                                     std::to_string(h) + " w=" + std::to_string(mw)));
        const HostImage in = test::random_image(t, w, h, rng, rng() % 2 ? 3 : 0);  // ties too
        Image bright = test::poisoned(ctx, t, w, h), dark = test::poisoned(ctx, t, w, h);
        ctx.morph(ctx.upload(in), bright, dark, MorphParams{mw});
        HostImage b(t, w, h), d(t, w, h);
        reference::morph(in.view(), b.view(), d.view(), mw);
        EXPECT_EQ(test::bit_difference(ctx.download(bright), b), "");
        EXPECT_EQ(test::bit_difference(ctx.download(dark), d), "");
      }
  }
  std::string msg;
  EXPECT_EQ(category_of([&] { Context::open("opencl,k1=texture"); }, &msg), ErrorCategory::invalid_argument);
  EXPECT_NE(msg.find("texture"), std::string::npos) << msg;
  EXPECT_NE(msg.find("local, register, vector"), std::string::npos) << msg;
  EXPECT_EQ(category_of([&] { Context::open("opencl,no_such_option=1"); }, &msg), ErrorCategory::invalid_argument);
  EXPECT_NE(msg.find("max_alloc_bytes"), std::string::npos) << msg;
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

// K4 with `fuse` sweeps per launch (the k4_fuse variant), on a context opened once per depth.
HostImage run_flow(const HostImage& a, const HostImage& b, const FlowParams& p, const char* fuse, HostImage* v) {
  static std::map<std::string, Context> contexts;
  auto it = contexts.find(fuse);
  if (it == contexts.end()) it = contexts.emplace(fuse, Context::open(std::string("opencl,k4_fuse=") + fuse)).first;
  Context& ctx = it->second;
  const FlowResult r = ctx.horn_schunck(ctx.upload(a), ctx.upload(b), p);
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
  (void)ctx;  // opened only to skip where OpenCL cannot run
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (FlowVariant variant : {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor})
    for (auto [w, h] : std::vector<std::pair<int, int>>{{1, 1}, {1, 37}, {53, 1}, {5, 3}, {67, 45}, {131, 70}})
      for (PixelType t : {PixelType::u8, PixelType::f32}) {
        SCOPED_TRACE(test::trace(
            "opencl", seed,
            std::string(to_string(variant)) + " " + to_string(t) + " " + std::to_string(w) + "x" + std::to_string(h)));
        const HostImage a = test::spotty_image(t, w, h, rng), b = test::spotty_image(t, w, h, rng);
        FlowParams p;
        p.variant = variant;
        p.iterations = 23;  // not a multiple of any fusion depth: a short last launch
        p.alpha = 0.05;
        p.omega = 1.9;
        HostImage pv, fv, f3v;
        const HostImage pu = run_flow(a, b, p, "1", &pv);
        const char* gpu_depth = variant == FlowVariant::jacobi ? "8" : "2";  // the GPU default
        const HostImage fu = run_flow(a, b, p, gpu_depth, &fv);
        const HostImage f3u = run_flow(a, b, p, "3", &f3v);
        EXPECT_EQ(test::bit_difference(fu, pu), "");
        EXPECT_EQ(test::bit_difference(fv, pv), "");
        EXPECT_EQ(test::bit_difference(f3u, pu), "");
        EXPECT_EQ(test::bit_difference(f3v, pv), "");
        const Flow s = spec_flow(a, b, p);
        double umax = 0, err = 0;
        for (int i = 0; i < w * h; ++i) {
          umax = std::max({umax, std::abs(s.u[i]), std::abs(s.v[i])});
          err = std::max(
              {err, std::abs(pu.at<float>(i % w, i / w) - s.u[i]), std::abs(pv.at<float>(i % w, i / w) - s.v[i])});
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
      const auto fits =
          ctx.fit(ctx.upload(frame), std::span<const Candidate>(r.candidates), ctx.make_fit_plan(cfg.fit));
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

// A long stream through the double-buffered, two-queue FrameStream (upload of frame N+1 on
// the transfer queue while frame N computes): every result equals run() on the same frame,
// and device memory is the same after every frame (the second frame buffer is made once, at
// the first submit). Frames alternate between three images so a buffer mix-up shows.
TEST(OpenCL, FrameStreamLongEqualsRunMemoryConstant) {
  DAA_OPEN_OR_SKIP(ctx, "opencl");
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("opencl", seed, "u8 211x97, 30 frames"));
  std::mt19937_64 rng(seed);
  PipelineConfig cfg;
  cfg.width = 211;
  cfg.height = 97;
  cfg.select.threshold = 0.03;
  cfg.select.radius = 3;
  FramePipeline pipe = ctx.make_pipeline(cfg);
  std::vector<HostImage> frames;
  for (int i = 0; i < 3; ++i) frames.push_back(test::spotty_image(PixelType::u8, 211, 97, rng));
  std::vector<FrameResult> expected;
  for (const auto& f : frames) expected.push_back(pipe.run(f));
  ASSERT_NE(expected[0].candidates, expected[1].candidates) << "the frames must differ for a mix-up to show";
  FrameStream stream(pipe);
  std::vector<std::future<FrameResult>> pending;
  std::vector<std::size_t> held, peaks;
  for (int i = 0; i < 30; ++i) {
    pending.push_back(stream.submit(frames[i % 3]));
    if (pending.size() == 3 || i == 29)  // up to three in flight: both buffers and a waiting frame
      while (!pending.empty()) {
        const int k = i + 1 - static_cast<int>(pending.size());
        const FrameResult r = pending.front().get();
        pending.erase(pending.begin());
        EXPECT_EQ(r.candidates, expected[k % 3].candidates) << "frame " << k;
        ASSERT_EQ(r.fits.size(), expected[k % 3].fits.size()) << "frame " << k;
        for (std::size_t j = 0; j < r.fits.size(); ++j)
          EXPECT_EQ(r.fits[j].descriptor, expected[k % 3].fits[j].descriptor) << "frame " << k;
      }
    // Measured with nothing in flight: a computing frame holds its few-KB fit buffers.
    if (pending.empty()) {
      held.push_back(ctx.memory_stats().current);
      peaks.push_back(ctx.memory_stats().peak);
    }
  }
  stream.finish();
  for (std::size_t i = 1; i < held.size(); ++i) {
    EXPECT_EQ(held[i], held[0]) << "device bytes after batch " << i;
    EXPECT_EQ(peaks[i], peaks[0]) << "peak device bytes after batch " << i;
  }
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
  // The mask is a device image of the frame's size, itself banded above the limit.
  for (auto [t, with_mask] : std::vector<std::pair<PixelType, bool>>{
           {PixelType::u8, false}, {PixelType::u8, true}, {PixelType::f32, false}, {PixelType::f32, true}}) {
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
      // 30 frame rows per buffer: bands of 30 - 2 * max(3 + 4, 7) = 16 core rows, 9 bands; the
      // mask is held in bands of 30 (u8) or 120 (f32) rows.
      const std::string limit = std::to_string(30 * w * pixel_size(t));
      Context tiled = Context::open("opencl,max_alloc_bytes=" + limit);
      FramePipeline pt = tiled.make_pipeline(cfg), pw = whole.make_pipeline(cfg);
      EXPECT_LT(pt.device_bytes_beyond_input(), pw.device_bytes_beyond_input());
      Image mt, mw;
      if (with_mask) mt = tiled.upload(mask), mw = whole.upload(mask);
      if (with_mask) {
        EXPECT_TRUE(opencl::cl(detail::buffer_of(mt)).banded());
      }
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
      // A stream on a banded pipeline uploads band by band inside each frame's compute.
      FrameStream stream(pt, with_mask ? &mt : nullptr);
      auto f1 = stream.submit(frame.view()), f2 = stream.submit(frame.view());
      EXPECT_EQ(f1.get().candidates, want);
      EXPECT_EQ(f2.get().candidates, want);
    }
  }
}

// ---------------------------------------------------------------- the tiler (standalone kernels)

bool is_banded(const Image& img) { return opencl::cl(detail::buffer_of(img)).banded(); }

// K1 and K2 on images above a small artificial allocation limit: the images are row bands,
// the kernels run on windows with halos (tiler.cpp), and the maps and candidate lists equal
// the reference bit for bit. Limits of 4w + 2 .. 4w + 13 rows give cores of 2..13 rows, so
// cuts fall everywhere relative to the spots, the halo and the odd sizes.
// (K1's register path is the one a CPU device picks; the local-memory path is checked below.)
TEST(OpenCL, MorphAndSelectTiledByAllocationLimit) {
  DAA_OPEN_OR_SKIP(ctx0, "opencl");
  (void)ctx0;  // opened only to skip where OpenCL cannot run
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (auto [w, h] : std::vector<std::pair<int, int>>{{1, 301}, {67, 45}, {257, 131}, {1, 1}})
      // w = 2 (the default, built by every suite) for all types; a wider halo for u8 only,
      // to keep the program builds (W is a build option) to one more.
      for (int mw : t == PixelType::u8 ? std::vector<int>{2, 3} : std::vector<int>{2}) {
        // K2's candidate list (8 bytes per (q+1)^2 pixels, 2 bytes/pixel at q = 1) must fit a
        // window of a few rows too: at least the list of 8 rows at q = 1, 16w + 64 bytes.
        const int rows = 4 * mw + 2 + static_cast<int>(rng() % 12);
        const std::size_t bytes = std::max<std::size_t>(16 * static_cast<std::size_t>(w) + 64,
                                                        static_cast<std::size_t>(rows) * w * pixel_size(t));
        const std::string limit = std::to_string(bytes);
        SCOPED_TRACE(test::trace("opencl", seed,
                                 std::string(to_string(t)) + " " + std::to_string(w) + "x" + std::to_string(h) +
                                     " w=" + std::to_string(mw) + " limit=" + limit));
        Context ctx = Context::open("opencl,max_alloc_bytes=" + limit);
        const HostImage in = test::spotty_image(t, w, h, rng);
        const Image din = ctx.upload(in);
        EXPECT_EQ(is_banded(din), in.size_bytes() > bytes);
        Image bright = test::poisoned(ctx, t, w, h), dark = test::poisoned(ctx, t, w, h);
        ctx.morph(din, bright, dark, MorphParams{mw});
        HostImage b(t, w, h), d(t, w, h);
        reference::morph(in.view(), b.view(), d.view(), mw);
        EXPECT_EQ(test::bit_difference(ctx.download(bright), b), "");
        EXPECT_EQ(test::bit_difference(ctx.download(dark), d), "");
        EXPECT_EQ(test::bit_difference(ctx.download(din), in), "") << "banded upload/download";

        // K2 on the banded maps, with a banded mask; n below the frame's count so the cut
        // happens after the bands' lists are merged.
        HostImage mask(PixelType::u8, w, h);
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x) mask.at<std::uint8_t>(x, y) = (rng() % 4) ? 255 : 0;
        const Image dmask = ctx.upload(mask);
        const ConstImageView mv = mask.view();
        SelectParams sp;
        sp.threshold = 0.01;
        sp.radius = 1 + static_cast<int>(rng() % 4);
        const auto args = detail::make_select_args(t, sp);
        const std::size_t all = reference::select(b.view(), nullptr, args).size();
        sp.max_count = std::max<int>(1, static_cast<int>(all * 2 / 3));
        const auto cut = detail::make_select_args(t, sp);
        for (bool masked : {false, true}) {
          SCOPED_TRACE(std::string("q=") + std::to_string(sp.radius) + (masked ? " masked" : ""));
          const auto got = ctx.select(bright, Polarity::bright, sp, masked ? &dmask : nullptr);
          const auto want = reference::select(b.view(), masked ? &mv : nullptr, cut);
          ASSERT_EQ(got.size(), want.size());
          for (std::size_t i = 0; i < got.size(); ++i) {
            EXPECT_EQ(got[i].x, want[i].x) << i;
            EXPECT_EQ(got[i].y, want[i].y) << i;
            EXPECT_EQ(got[i].response, want[i].response / pixel_scale(t)) << i;
          }
        }
      }
}

// K3 on a banded frame: each point's window is gathered with a halo of r rows, so the fits
// equal the untiled context's bit for bit (same kernel, same window), including points on
// the frame's first and last rows and on every band cut.
TEST(OpenCL, FitTiledByAllocationLimit) {
  DAA_OPEN_OR_SKIP(whole, "opencl");
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : {PixelType::u8, PixelType::f32}) {
    const int w = 61, h = 97, rows = 2 * 7 + 2 + static_cast<int>(rng() % 10);
    const std::string limit = std::to_string(static_cast<std::size_t>(rows) * w * pixel_size(t));
    SCOPED_TRACE(test::trace("opencl", seed, std::string(to_string(t)) + " 61x97 limit=" + limit));
    Context tiled = Context::open("opencl,max_alloc_bytes=" + limit);
    const HostImage frame = test::spotty_image(t, w, h, rng);
    const Image dt = tiled.upload(frame), dw = whole.upload(frame);
    ASSERT_TRUE(is_banded(dt));
    std::vector<Point> at;
    for (int y = 0; y < h; y += 1 + static_cast<int>(rng() % 5)) at.push_back(Point{static_cast<int>(rng() % w), y});
    at.push_back(Point{0, h - 1});
    FitParams fp;
    fp.refine = static_cast<int>(rng() % 2) * 3;  // the host-refined path reads the same windows
    const auto got = tiled.fit(dt, at, tiled.make_fit_plan(fp));
    const auto want = whole.fit(dw, at, whole.make_fit_plan(fp));
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].x, want[i].x) << i;
      EXPECT_EQ(got[i].y, want[i].y) << i;
      EXPECT_EQ(got[i].descriptor, want[i].descriptor) << "point " << i << " y=" << at[i].y;
      EXPECT_EQ(got[i].sse, want[i].sse) << i;
    }
  }
}

// K4 on banded images: rounds of k sweeps on windows with halos of k + 1 (Jacobi) or 4k + 1
// (four-colour) rows, halos exchanged through the banded u, v between rounds. Every core pixel
// then runs the same float operations on the same values as untiled, so u, v, |w|^2 and the
// mask equal the untiled context's bit for bit (poisoned |w|^2 and mask, a random initial
// flow); against float64 SPEC the bound of HornSchunckFusedEqualsPlainAndSpec holds.
TEST(OpenCL, HornSchunckTiledByAllocationLimit) {
  DAA_OPEN_OR_SKIP(whole, "opencl");
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (FlowVariant variant : {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor})
    for (auto [w, h] : std::vector<std::pair<int, int>>{{1, 97}, {67, 45}, {131, 70}}) {
      // 24 f32 rows per allocation: Jacobi rounds of 5 sweeps (halo 6), four-colour of 1
      // (halo 6), 12 core rows; the u8 frames are banded only when 1 column wide.
      const std::string limit = std::to_string(24 * 4 * w);
      SCOPED_TRACE(test::trace(
          "opencl", seed,
          std::string(to_string(variant)) + " u8 " + std::to_string(w) + "x" + std::to_string(h) + " limit=" + limit));
      Context tiled = Context::open("opencl,max_alloc_bytes=" + limit);
      const HostImage a = test::spotty_image(PixelType::u8, w, h, rng),
                      b = test::spotty_image(PixelType::u8, w, h, rng);
      HostImage iu = test::random_image(PixelType::f32, w, h, rng), iv = test::random_image(PixelType::f32, w, h, rng);
      FlowParams p;
      p.variant = variant;
      p.iterations = 23;
      p.alpha = 0.05;
      p.omega = 1.9;
      p.tau = 0.3;
      struct Out {
        HostImage u, v, mag, mask;
      };
      auto run = [&](Context& ctx) {
        const Image d1 = ctx.upload(a), d2 = ctx.upload(b), u = ctx.upload(iu), v = ctx.upload(iv);
        Image mag = test::poisoned(ctx, PixelType::f32, w, h), mask = test::poisoned(ctx, PixelType::u8, w, h);
        detail::FlowArgs args{p};
        args.params.want_magnitude = args.params.want_mask = true;
        args.magnitude = &detail::buffer_of(mag);
        args.mask = &detail::buffer_of(mask);
        detail::banded_horn_schunck(detail::backend_of(ctx), detail::buffer_of(d1), detail::buffer_of(d2),
                                    detail::buffer_of(u), detail::buffer_of(v), args);
        EXPECT_EQ(is_banded(u), &ctx == &tiled);
        return Out{ctx.download(u), ctx.download(v), ctx.download(mag), ctx.download(mask)};
      };
      const Out got = run(tiled), want = run(whole);
      EXPECT_EQ(test::bit_difference(got.u, want.u), "");
      EXPECT_EQ(test::bit_difference(got.v, want.v), "");
      EXPECT_EQ(test::bit_difference(got.mag, want.mag), "");
      EXPECT_EQ(test::bit_difference(got.mask, want.mask), "");
      if (w == 67) {  // the public API from zero flow, against float64 SPEC
        const FlowResult r = tiled.horn_schunck(tiled.upload(a), tiled.upload(b), p);
        const HostImage u = tiled.download(r.u), v = tiled.download(r.v);
        const Flow s = spec_flow(a, b, p);
        double umax = 0, err = 0;
        for (int i = 0; i < w * h; ++i) {
          umax = std::max({umax, std::abs(s.u[i]), std::abs(s.v[i])});
          err = std::max(
              {err, std::abs(u.at<float>(i % w, i / w) - s.u[i]), std::abs(v.at<float>(i % w, i / w) - s.v[i])});
        }
        EXPECT_LE(err, (variant == FlowVariant::sor ? 4e-4 : 1e-4) * (1 + umax)) << "max|u| " << umax;
      }
    }
}

// Where even a minimal window cannot be allocated: out_of_memory naming the kernel, the
// sizes and the limit, and the context stays usable.
TEST(OpenCL, TilerRefusesWhatCannotFit) {
  DAA_OPEN_OR_SKIP(ctx0, "opencl");
  (void)ctx0;  // opened only to skip where OpenCL cannot run
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("opencl", seed, "u8 67x45, 10 f32 rows"));
  std::mt19937_64 rng(seed);
  const std::string limit = std::to_string(10 * 4 * 67);  // K4 four-colour needs 18 rows
  Context ctx = Context::open("opencl,max_alloc_bytes=" + limit);
  const HostImage a = test::random_image(PixelType::u8, 67, 45, rng);
  const Image da = ctx.upload(a);
  std::string msg;
  EXPECT_EQ(category_of([&] { ctx.horn_schunck(da, da); }, &msg), ErrorCategory::out_of_memory);
  EXPECT_NE(msg.find("K4"), std::string::npos) << msg;
  EXPECT_NE(msg.find("67x45"), std::string::npos) << msg;
  EXPECT_NE(msg.find(limit + " bytes"), std::string::npos) << msg;
  const MorphMaps maps = ctx.morph(da);  // the context still works (K1 runs tiled here)
  HostImage b(PixelType::u8, 67, 45), d(PixelType::u8, 67, 45);
  reference::morph(a.view(), b.view(), d.view(), 2);
  EXPECT_EQ(test::bit_difference(ctx.download(maps.bright), b), "");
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
  (void)ctx;  // opened only to skip where OpenCL cannot run
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("opencl", seed, "u8 4096x4096 jacobi"));
  std::mt19937_64 rng(seed);
  const HostImage a = test::spotty_image(PixelType::u8, 4096, 4096, rng),
                  b = test::spotty_image(PixelType::u8, 4096, 4096, rng);
  for (FlowVariant variant : {FlowVariant::jacobi, FlowVariant::gauss_seidel}) {
    FlowParams p;
    p.variant = variant;
    p.iterations = 8;  // one fused launch for jacobi, four for four-colour: lean for CI
    HostImage pu, fu;
    const double plain = median_ms([&] { pu = run_flow(a, b, p, "1", nullptr); }, 1);
    const double fused =
        median_ms([&] { fu = run_flow(a, b, p, variant == FlowVariant::jacobi ? "8" : "2", nullptr); }, 1);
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
