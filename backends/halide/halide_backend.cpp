// backends/halide/halide_backend.cpp - the "halide" backend (host CPU): buffers in host
// memory, the error handler, the registry row. The kernels are in halide_launchers.cpp.
#include "halide_backend.h"

#include <atomic>
#include <cstring>
#include <mutex>

#include "halide_launchers.h"

namespace daa::halide {

// ---------------------------------------------------------------- buffers

HostBuffer::HostBuffer(detail::MemoryCounter& c, PixelType t, int w, int h) : counter(c) {
  type = t;
  width = w;
  height = h;
  size = bytes();
  // aligned_alloc wants a multiple of the alignment; one more vector of slack is harmless.
  const std::size_t padded = (size + 127) / 64 * 64;
  data = std::aligned_alloc(64, padded);
  if (!data)
    throw Error(ErrorCategory::out_of_memory,
                "halide: cannot allocate " + std::to_string(size) + " bytes for a " + std::to_string(w) + "x" +
                    std::to_string(h) + " image");
  counter.add(size);
}

HostBuffer::~HostBuffer() {
  std::free(data);
  counter.remove(size);
}

Halide::Runtime::Buffer<void, 2> HostBuffer::hb() const {
  halide_type_t t = type == PixelType::u8    ? halide_type_t(halide_type_uint, 8)
                    : type == PixelType::u16 ? halide_type_t(halide_type_uint, 16)
                                             : halide_type_t(halide_type_float, 32);
  return Halide::Runtime::Buffer<void, 2>(t, data, width, height);
}

const HostBuffer& host(const detail::Buffer& b) { return static_cast<const HostBuffer&>(b); }
HostBuffer& host(detail::Buffer& b) { return static_cast<HostBuffer&>(b); }

// ---------------------------------------------------------------- errors

namespace {
// Halide calls this instead of printing and aborting; user_context is the launcher's Call.
void on_halide_error(void* user_context, const char* message) {
  if (user_context) static_cast<Call*>(user_context)->message += message;
}
}  // namespace

void install_error_handler() {
  static std::once_flag once;
  std::call_once(once, [] { halide_set_error_handler(&on_halide_error); });
}

void check(int rc, const Call& call, const char* pipeline) {
  if (rc == 0) return;
  std::string msg = call.message;
  while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
  if (msg.empty()) msg = "(no message)";
  const auto cat = rc == halide_error_code_out_of_memory ? ErrorCategory::out_of_memory : ErrorCategory::device;
  throw Error(cat, "halide pipeline " + std::string(pipeline) + " failed (error " + std::to_string(rc) + "): " + msg);
}

// ---------------------------------------------------------------- the backend

namespace {

std::atomic<bool> g_flow_untiled{false};

// The x86 level Halide's multi-target wrapper picks on this CPU (the same feature tests).
std::string cpu_level() {
#if defined(__aarch64__)
  return "arm-64 (NEON)";  // one target (DAA_HALIDE_CPU_TARGETS), no dispatch
#else
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl"))
    return "avx512_skylake";
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("f16c"))
    return "avx2";
  return "x86-64 (sse2)";
#endif
}

class HalideCpuBackend final : public detail::Backend {
 public:
  explicit HalideCpuBackend(bool untiled) : untiled_(untiled) { install_error_handler(); }

  std::string name() const override { return "halide"; }
  DeviceInfo device() const override { return info(); }
  static DeviceInfo info() {
    return {"host cpu (Halide AOT, " + cpu_level() + ")", "", "Halide 21.0.0", "cpu"};
  }

  std::unique_ptr<detail::Buffer> allocate(PixelType type, int width, int height) override {
    return std::make_unique<HostBuffer>(memory_, type, width, height);
  }
  void upload(ConstImageView src, detail::Buffer& dst) override { copy_image(src, host(dst).view()); }
  void download(const detail::Buffer& src, ImageView dst) override { copy_image(host(src).view(), dst); }

  void morph(const detail::Buffer& in, detail::Buffer& bright, detail::Buffer& dark, const MorphParams& p) override {
    launch_morph(host(in), host(bright), host(dark), p);
  }
  std::vector<detail::RawCandidate> select(const detail::Buffer& response, const detail::Buffer* mask,
                                           const detail::SelectArgs& args) override {
    return launch_select(memory_, host(response), mask ? &host(*mask) : nullptr, args);
  }
  std::shared_ptr<const void> make_fit_plan(std::shared_ptr<const detail::FitTemplates> t) override {
    return halide::make_fit_plan(*t);
  }
  std::vector<Fit> fit(const detail::Buffer& frame, std::span<const Point> at, const detail::FitTemplates& t,
                       const void* plan) override {
    return launch_fit(host(frame), at, t, *static_cast<const FitPlan*>(plan));
  }
  void horn_schunck(const detail::Buffer& i1, const detail::Buffer& i2, detail::Buffer& u, detail::Buffer& v,
                    const detail::FlowArgs& args) override {
    launch_horn_schunck(memory_, flow_scratch_, host(i1), host(i2), host(u), host(v), args, untiled_);
  }

 private:
  bool untiled_;
  std::unique_ptr<FlowScratch> flow_scratch_;
};

}  // namespace

namespace testing {
void set_flow_untiled(bool untiled) { g_flow_untiled = untiled; }
}  // namespace testing

std::vector<detail::BackendEntry> registry_entries() {
  std::vector<detail::BackendEntry> out;
  detail::BackendEntry e;
  e.name = "halide";
  e.priority = 20;
  e.probe = [] { return std::vector<DeviceInfo>{HalideCpuBackend::info()}; };
  e.open = [](const std::string& selector) -> std::unique_ptr<detail::Backend> {
    if (!selector.empty() && selector != "0" && selector != "cpu")
      throw Error(ErrorCategory::invalid_argument,
                  "device = '" + selector + "' is unknown for backend 'halide' (its one device is 0, 'cpu')");
    return std::make_unique<HalideCpuBackend>(g_flow_untiled.load());
  };
  out.push_back(std::move(e));
  return out;
}

}  // namespace daa::halide
