// tests/test_faults.cpp - injected device faults (docs/RELIABILITY.md, issue 16). Each device
// backend counts its allocations, kernel launches and transfers (backends/faults.h); the open
// spec options fail_alloc=N, fail_launch=N, fail_transfer=N make the N-th one fail as a driver
// does, lose_device=N loses the device at the N-th launch. For every operation of a pipeline
// frame and of a K4 call, on a fresh context each time, the call must throw out_of_memory or
// device naming the operation, give back every byte it took, and leave a context whose next
// call equals a clean run bit for bit (or that says it is unusable and refuses everything).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <iostream>
#include <iterator>
#include <memory>
#include <optional>
#include <random>
#include <regex>

#include "backends/backend.h"
#include "harness.h"
#include "host/src/access.h"

namespace daa {
namespace {

using detail::FaultKind;
using Bytes = std::vector<unsigned char>;

constexpr FaultKind kKinds[] = {FaultKind::allocation, FaultKind::launch, FaultKind::transfer};
constexpr int kWidth = 97, kHeight = 61;  // odd: no tile divides it

const char* option_of(FaultKind kind) {
  return kind == FaultKind::allocation ? "fail_alloc" : kind == FaultKind::launch ? "fail_launch" : "fail_transfer";
}

// What a failing operation of `kind` must be named as in the error (the driver call; on
// Halide the backend's own call of its runtime, or the pipeline).
std::regex operation_name(const std::string& backend, FaultKind kind) {
  if (backend.rfind("halide", 0) == 0)
    return std::regex(kind == FaultKind::allocation ? "device allocation of \\d+ bytes"
                      : kind == FaultKind::launch   ? "halide-\\w+ pipeline \\w+ failed"
                                                    : "copy to the (device|host)");
  if (backend.rfind("opencl", 0) == 0)
    return std::regex(kind == FaultKind::allocation ? "clCreateBuffer"
                      : kind == FaultKind::launch   ? "clEnqueueNDRangeKernel\\(\\w+\\)"
                                                    : "clEnqueue(Read|Write|Copy|Fill)Buffer");
  return std::regex(kind == FaultKind::allocation ? "allocating \\d+ bytes of device memory"
                    : kind == FaultKind::launch   ? "vkQueueSubmit\\(kernels \\w+"
                                                  : "transfer");
}

struct Counts {
  long long n[3] = {0, 0, 0};
  long long operator[](FaultKind k) const { return n[static_cast<int>(k)]; }
};
Counts counts(Context& ctx) {
  Counts c;
  const detail::FaultPlan* plan = detail::backend_of(ctx).faults();
  if (plan)
    for (FaultKind k : kKinds) c.n[static_cast<int>(k)] = plan->count(k);
  return c;
}

template <class T>
void append(Bytes& out, const T& v) {
  const auto* p = reinterpret_cast<const unsigned char*>(&v);
  out.insert(out.end(), p, p + sizeof(T));
}
void append(Bytes& out, const HostImage& img) {
  const auto* p = static_cast<const unsigned char*>(img.data());
  out.insert(out.end(), p, p + img.size_bytes());
}

// One workload: its setup (plans, inputs, and a first call, after which lazily made scratch
// exists), and the call under test, whose result comes back as bytes to compare exactly.
struct Workload {
  std::string name;
  std::function<void(Context&)> setup;
  std::function<Bytes(Context&)> call;
  std::function<void()> teardown;  ///< drops the plan and inputs
  bool streams = false;            ///< only where uploads overlap kernels (else it is run())
};

// Six Gaussian blobs (three bright, three dark) inside the frame, so that K2 finds candidates
// and K3 runs in every frame (spotty_image plants one spot at this size, sometimes at an edge).
void plant_blobs(HostImage& img, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> ux(12, img.width() - 12), uy(12, img.height() - 12);
  for (int k = 0; k < 6; ++k) {
    const double cx = ux(rng), cy = uy(rng), a = (k % 2 ? -90.0 : 90.0);
    for (int y = 0; y < img.height(); ++y)
      for (int x = 0; x < img.width(); ++x) {
        const double d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
        const double v = img.at<std::uint8_t>(x, y) + a * std::exp(-d2 / (2 * 1.5 * 1.5));
        img.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
      }
  }
}

PipelineConfig frame_config() {
  PipelineConfig cfg;
  cfg.width = kWidth;
  cfg.height = kHeight;
  cfg.type = PixelType::u8;
  cfg.select.threshold = 0.05;
  cfg.select.max_count = 16;
  cfg.fit.r = 5;
  cfg.fit.sigma_count = 6;
  return cfg;
}

std::shared_ptr<HostImage> blob_frame(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto frame = std::make_shared<HostImage>(test::spotty_image(PixelType::u8, kWidth, kHeight, rng));
  plant_blobs(*frame, rng);
  return frame;
}

Bytes bytes_of(const FrameResult& r) {
  Bytes out;
  append(out, r.candidates.size());
  for (const auto& c : r.candidates) {
    append(out, c.x);
    append(out, c.y);
    append(out, c.response);
    append(out, c.polarity);
  }
  for (const auto& f : r.fits) {
    append(out, f.x);
    append(out, f.y);
    append(out, f.descriptor);
    append(out, f.sse);
    append(out, f.u0);
    append(out, f.v0);
    append(out, f.sigma_x_index);
    append(out, f.sigma_y_index);
  }
  return out;
}

Workload pipeline_frame(std::uint64_t seed) {
  auto frame = blob_frame(seed);
  auto pipeline = std::make_shared<std::optional<FramePipeline>>();
  auto run = [frame, pipeline](Context&) { return bytes_of((*pipeline)->run(frame->view())); };
  return {"pipeline frame",
          [pipeline, run](Context& ctx) {
            pipeline->emplace(ctx.make_pipeline(frame_config()));
            run(ctx);
          },
          run, [pipeline] { pipeline->reset(); }};
}

// The same frames through a FrameStream: on OpenCL the upload runs on the stream's uploader
// thread and its second queue, the kernels on its compute thread.
Workload stream_frame(std::uint64_t seed) {
  struct State {
    std::optional<FramePipeline> pipeline;
    std::unique_ptr<FrameStream> stream;  // before the pipeline it streams through
  };
  auto frame = blob_frame(seed);
  auto state = std::make_shared<State>();
  auto run = [frame, state](Context&) { return bytes_of(state->stream->submit(frame->view()).get()); };
  auto drop = [state] {
    state->stream.reset();
    state->pipeline.reset();
  };
  return {"stream frame",
          [state, run, drop](Context& ctx) {
            drop();
            state->pipeline.emplace(ctx.make_pipeline(frame_config()));
            state->stream = std::make_unique<FrameStream>(*state->pipeline);
            run(ctx);
          },
          run, drop, true};
}

Workload flow_call(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto frames = std::make_shared<std::pair<HostImage, HostImage>>(
      test::spotty_image(PixelType::u8, kWidth, kHeight, rng), test::spotty_image(PixelType::u8, kWidth, kHeight, rng));
  auto images = std::make_shared<std::pair<Image, Image>>();
  FlowParams p;
  p.variant = FlowVariant::jacobi;  // ping-pong buffers and, at an odd count, the copy back
  p.iterations = 7;
  p.want_magnitude = true;
  p.want_mask = true;
  p.tau = 1e-4;
  auto run = [images, p](Context& ctx) {
    const FlowResult r = ctx.horn_schunck(images->first, images->second, p);
    Bytes out;
    for (const Image* img : {&r.u, &r.v, &r.magnitude, &r.mask}) append(out, ctx.download(*img));
    return out;
  };
  return {"K4 call",
          [frames, images, run](Context& ctx) {
            images->first = ctx.upload(frames->first);
            images->second = ctx.upload(frames->second);
            run(ctx);
          },
          run, [images] { *images = {}; }};
}

bool built(const std::string& backend) {
  for (const auto& b : list_backends())
    if (b.name == backend) return true;
  return false;
}

// Where the two results first differ ("" when equal).
std::string difference(const Bytes& a, const Bytes& b) {
  if (a == b) return "";
  std::size_t i = 0;
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  return "results differ from byte " + std::to_string(i) + " (sizes " + std::to_string(a.size()) + ", " +
         std::to_string(b.size()) + ")";
}

class Faults : public ::testing::TestWithParam<std::string> {
 protected:
  // Opens the backend clean, or skips (fails where DAA_REQUIRE_BACKENDS names it).
  bool open_clean(std::optional<Context>& out) {
    const std::string name = GetParam().substr(0, GetParam().find(','));
    if (!built(name)) {
      if (test::required(name)) {
        ADD_FAILURE() << name << " is required but not built";
      }
      return false;
    }
    test::open_or_skip(GetParam(), out);
    if (out && !detail::backend_of(*out).faults()) {
      ADD_FAILURE() << GetParam() << " has no fault hook";
      out.reset();
    }
    return out.has_value();
  }

  // Runs `failing`, which must throw the injected fault of `kind` (out_of_memory or device,
  // naming the operation).
  static void expect_fault(const std::string& backend, FaultKind kind, const std::function<void()>& failing) {
    try {
      failing();
      ADD_FAILURE() << "no error from the failed " << detail::to_string(kind);
    } catch (const Error& e) {
      EXPECT_TRUE(e.category() == ErrorCategory::out_of_memory || e.category() == ErrorCategory::device)
          << to_string(e.category()) << ": " << e.what();
      EXPECT_TRUE(std::regex_search(e.what(), operation_name(backend, kind))) << "unnamed operation: " << e.what();
    }
  }

  // After a fault: an unusable context must refuse the call (true: it did); a usable one must
  // run it exactly as a clean context does (true: it did).
  static bool next_call_ok(Context& ctx, const Workload& w, const Bytes& expected, int& unusable) {
    if (!ctx.usable()) {
      ++unusable;
      try {
        w.call(ctx);
        ADD_FAILURE() << "an unusable context ran a call";
      } catch (const Error& e) {
        EXPECT_EQ(e.category(), ErrorCategory::device) << e.what();
      }
      return false;
    }
    try {
      const Bytes next = w.call(ctx);
      EXPECT_EQ(difference(next, expected), "") << "the call after the failure differs from a clean run";
      return next == expected;
    } catch (const Error& e) {
      ADD_FAILURE() << "the call after the failure threw: " << e.what();
      return false;
    }
  }

  // Every operation, each kind, failed once on its own context: those of the setup (the plan
  // or the inputs, and the first call) and those of a later call.
  void inject_each(const Workload& w) {
    const std::string backend = GetParam();
    const std::uint64_t seed = test::fresh_seed();
    SCOPED_TRACE(test::trace(backend, seed, w.name));
    std::optional<Context> clean;
    if (!open_clean(clean)) return;
    if (w.streams && !detail::backend_of(*clean).uploads_concurrently())
      GTEST_SKIP() << GetParam() << " completes a stream's frames inside submit() as run() does: the pipeline frame "
                   << "case covers it";
    const Counts opened = counts(*clean);
    w.setup(*clean);
    const Counts before = counts(*clean);
    const Bytes expected = w.call(*clean);
    const Counts after = counts(*clean);
    ASSERT_GT(expected.size(), sizeof(std::size_t) + 64) << "the clean call found nothing to compare";
    ASSERT_EQ(w.call(*clean), expected) << "the clean run is not deterministic";
    w.teardown();
    const std::size_t kept = clean->memory_stats().current;  // the backend's own scratch
    int injected = 0, survived = 0, unusable = 0;
    for (FaultKind kind : kKinds) {
      const long long setup_ops = before[kind] - opened[kind], ops = after[kind] - before[kind];
      std::cout << "[ faults ] " << backend << " " << w.name << ": " << detail::to_string(kind) << " ops: " << setup_ops
                << " in the setup, " << ops << " in the call\n";
      if (kind != FaultKind::transfer) {
        EXPECT_GT(ops, 0) << "no " << detail::to_string(kind) << " counted";
      }
      for (long long i = 1; i <= setup_ops; ++i) {
        const long long n = opened[kind] + i;
        const std::string spec = backend + "," + option_of(kind) + "=" + std::to_string(n);
        SCOPED_TRACE(spec + " (operation " + std::to_string(i) + " of the setup)");
        Context ctx = test::open(spec);
        ++injected;
        expect_fault(backend, kind, [&] { w.setup(ctx); });
        EXPECT_EQ(counts(ctx)[kind], n) << "the fault was not the one asked for";
        w.teardown();
        EXPECT_LE(ctx.memory_stats().current, kept) << "device memory left counted after the failed setup";
        if (ctx.usable()) w.setup(ctx);
        if (next_call_ok(ctx, w, expected, unusable)) ++survived;
      }
      for (long long i = 1; i <= ops; ++i) {
        const long long n = before[kind] + i;
        const std::string spec = backend + "," + option_of(kind) + "=" + std::to_string(n);
        SCOPED_TRACE(spec + " (operation " + std::to_string(i) + " of the call)");
        Context ctx = test::open(spec);
        w.setup(ctx);
        ASSERT_EQ(counts(ctx)[kind], before[kind]) << "the setup's operations differ from the clean run's";
        const std::size_t held = ctx.memory_stats().current;
        ++injected;
        expect_fault(backend, kind, [&] { w.call(ctx); });
        EXPECT_EQ(counts(ctx)[kind], n) << "the fault was not the one asked for";
        EXPECT_EQ(ctx.memory_stats().current, held) << "device memory left counted after the failure";
        if (next_call_ok(ctx, w, expected, unusable)) ++survived;
        EXPECT_EQ(ctx.memory_stats().current, held) << "the call after the failure changed the device memory held";
      }
    }
    w.teardown();
    std::cout << "[ faults ] " << backend << " " << w.name << ": " << injected << " faults injected, " << survived
              << " survived (next call identical), " << unusable << " left the context unusable\n";
    RecordProperty("injected", injected);
    RecordProperty("survived", survived);
  }

  // The device lost at each launch of the call: usable() false, every later call a device error.
  void lose_each(const Workload& w) {
    const std::string backend = GetParam();
    const std::uint64_t seed = test::fresh_seed();
    SCOPED_TRACE(test::trace(backend, seed, w.name));
    std::optional<Context> clean;
    if (!open_clean(clean)) return;
    w.setup(*clean);
    const Counts before = counts(*clean);
    w.call(*clean);
    const long long launches = counts(*clean)[FaultKind::launch] - before[FaultKind::launch];
    ASSERT_GT(launches, 0);
    std::mt19937_64 rng(seed);
    const HostImage small = test::random_image(PixelType::u8, 13, 7, rng);
    for (long long i = 1; i <= launches; ++i) {
      const std::string spec = backend + ",lose_device=" + std::to_string(before[FaultKind::launch] + i);
      SCOPED_TRACE(spec);
      Context ctx = test::open(spec);
      w.setup(ctx);
      ASSERT_TRUE(ctx.usable());
      Image kept = ctx.upload(small);
      try {
        w.call(ctx);
        ADD_FAILURE() << "no error from the lost device";
      } catch (const Error& e) {
        EXPECT_EQ(e.category(), ErrorCategory::device) << e.what();
      }
      EXPECT_FALSE(ctx.usable());
      // Every later call, with or without images of its own, is refused.
      std::vector<std::pair<const char*, std::function<void()>>> calls = {
          {"the workload again", [&] { w.call(ctx); }},
          {"create_image", [&] { ctx.create_image(PixelType::u8, 13, 7); }},
          {"upload (new image)", [&] { ctx.upload(small); }},
          {"upload (into an image)",
           [&] {
             Image dst = kept;
             ctx.upload(small, dst);
           }},
          {"download", [&] { ctx.download(kept); }},
          {"morph", [&] { ctx.morph(kept); }},
          {"select", [&] { ctx.select(kept, Polarity::bright); }},
          {"make_fit_plan", [&] { ctx.make_fit_plan(); }},
          {"fit",
           [&] {
             ctx.fit(kept, std::vector<Point>{{6, 3}}, FitParams{});
           }},
          {"horn_schunck", [&] { ctx.horn_schunck(kept, kept); }},
          {"make_pipeline",
           [&] {
             PipelineConfig cfg;
             cfg.width = 13;
             cfg.height = 7;
             ctx.make_pipeline(cfg);
           }},
      };
      for (auto& [what, call] : calls) {
        try {
          call();
          ADD_FAILURE() << what << " ran on a lost device";
        } catch (const Error& e) {
          EXPECT_EQ(e.category(), ErrorCategory::device) << what << ": " << e.what();
        }
      }
      w.teardown();
    }
  }
};

TEST_P(Faults, EveryOperationOfAPipelineFrame) { inject_each(pipeline_frame(test::fresh_seed())); }
TEST_P(Faults, EveryOperationOfAStreamFrame) { inject_each(stream_frame(test::fresh_seed())); }
TEST_P(Faults, EveryOperationOfAHornSchunckCall) { inject_each(flow_call(test::fresh_seed())); }
TEST_P(Faults, LostDeviceAtEachLaunchOfAPipelineFrame) { lose_each(pipeline_frame(test::fresh_seed())); }
TEST_P(Faults, LostDeviceAtEachLaunchOfAHornSchunckCall) { lose_each(flow_call(test::fresh_seed())); }

// vulkan,force_staging=1: transfers through staging buffers and copy submissions (lavapipe's
// memory is unified, so the plain spec copies through mapped memory). halide-opencl and
// halide-vulkan: the Halide GPU targets CI runs (on PoCL and lavapipe); halide-cuda has the
// same hook (FaultOptions below) but no device here.
INSTANTIATE_TEST_SUITE_P(DeviceBackends, Faults,
                         ::testing::Values("opencl", "vulkan", "vulkan,force_staging=1", "halide-opencl",
                                           "halide-vulkan"),
                         test::backend_test_name);

// The options are declared (daa info lists them) and refuse what is not a count. The host CPU
// Halide backend declares none (halide_backend.cpp: it has no device to fail).
TEST(FaultOptions, DeclaredAndChecked) {
  const char* const kHooked[] = {"opencl", "vulkan", "halide-opencl", "halide-vulkan", "halide-cuda"};
  for (const auto& b : list_backends()) {
    if (b.name == "halide") {
      for (const auto& o : b.options) {
        EXPECT_TRUE(o.rfind("fail_", 0) != 0 && o.rfind("lose_", 0) != 0) << "halide lists " << o;
      }
    }
    if (std::find(std::begin(kHooked), std::end(kHooked), b.name) == std::end(kHooked)) continue;
    for (const char* key : {"fail_alloc", "fail_launch", "fail_transfer", "lose_device"}) {
      bool listed = false;
      for (const auto& o : b.options) listed = listed || o.rfind(key, 0) == 0;
      EXPECT_TRUE(listed) << b.name << " does not list " << key;
      if (!b.available) continue;
      try {
        Context::open(b.name + "," + key + "=0");
        ADD_FAILURE() << b.name << " took " << key << "=0";
      } catch (const Error& e) {
        EXPECT_EQ(e.category(), ErrorCategory::invalid_argument) << e.what();
        EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      }
    }
  }
}

}  // namespace
}  // namespace daa
