// backends/halide/halide_backend.cpp - the Halide backends ("halide" on the host CPU, and
// "halide-opencl", "halide-vulkan", "halide-cuda"): buffers, the error handler, the device
// probes, the registry rows. The kernels are in halide_launchers.cpp.
#include "halide_backend.h"

#include <dlfcn.h>
#if !defined(__aarch64__)
#include <cpuid.h>
#endif

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <mutex>

#include "halide_launchers.h"

#if DAA_HALIDE_VULKAN
#include <HalideRuntimeVulkan.h>
#endif

namespace daa::halide {

// ---------------------------------------------------------------- buffers

namespace {
halide_type_t halide_type(PixelType t) {
  return t == PixelType::u8    ? halide_type_t(halide_type_uint, 8)
         : t == PixelType::u16 ? halide_type_t(halide_type_uint, 16)
                               : halide_type_t(halide_type_float, 32);
}
std::string shape(PixelType t, int w, int h) {
  return std::to_string(w) + "x" + std::to_string(h) + " " + to_string(t);
}
}  // namespace

// ---------------------------------------------------------------- Vulkan allocations

bool WholeAllocation::needed(const halide_device_interface_t* device) {
#if DAA_HALIDE_VULKAN
  return device && device == halide_vulkan_device_interface();
#else
  (void)device;
  return false;
#endif
}

int WholeAllocation::attach(halide_buffer_t* alias, const halide_device_interface_t* device, Call& call,
                            FaultHook* hook) {
  release();
  hook_ = hook;
  const std::size_t bytes = padded(alias->size_in_bytes());
  const int elem = alias->type.bytes();  // 1, 2 or 4: divides 64
  dim_ = halide_dimension_t(0, static_cast<std::int32_t>(bytes / elem), 1);
  parent_ = halide_buffer_t{};
  parent_.type = alias->type;
  parent_.dimensions = 1;
  parent_.dim = &dim_;
  parent_.host = alias->host;
  const int rc = hooked(hook_, detail::FaultKind::allocation, halide_error_code_device_malloc_failed, call,
                        [&] { return halide_device_malloc(&call, &parent_, device); });
  if (rc != 0) return rc;
  alias->device = parent_.device;
  alias->device_interface = parent_.device_interface;
  alias_ = alias;
  return 0;
}

int WholeAllocation::to_device(Call& call) {
  if (!alias_ || !alias_->host_dirty()) return 0;
  const int rc = hooked(hook_, detail::FaultKind::transfer, halide_error_code_copy_to_device_failed, call, [&] {
    parent_.set_host_dirty(true);
    parent_.set_device_dirty(false);
    return halide_copy_to_device(&call, &parent_, parent_.device_interface);
  });
  if (rc == 0) alias_->set_host_dirty(false);
  return rc;
}

int WholeAllocation::to_host(Call& call) {
  if (!alias_ || !alias_->device_dirty()) return 0;
  const int rc = hooked(hook_, detail::FaultKind::transfer, halide_error_code_copy_to_host_failed, call, [&] {
    parent_.set_host_dirty(false);
    parent_.set_device_dirty(true);
    return halide_copy_to_host(&call, &parent_);
  });
  if (rc == 0) alias_->set_device_dirty(false);
  return rc;
}

void WholeAllocation::release() {
  if (!alias_) return;
  alias_->device = 0;
  alias_->device_interface = nullptr;
  alias_->set_device_dirty(false);
  alias_ = nullptr;
  Call call;  // nowhere to report a failure from here; the runtime frees on its own at exit
  parent_.set_device_dirty(false);
  halide_device_free(&call, &parent_);
}

void WholeAllocation::swap(WholeAllocation& o) {
  std::swap(hook_, o.hook_);
  std::swap(dim_, o.dim_);
  std::swap(parent_, o.parent_);
  parent_.dim = &dim_;
  o.parent_.dim = &o.dim_;
  // Each alias now points at the other allocation (its buffer swapped with the other's too).
  if (alias_) alias_->device = parent_.device;
  if (o.alias_) o.alias_->device = o.parent_.device;
}

// ---------------------------------------------------------------- images

HlBuffer::HlBuffer(detail::MemoryCounter& c, PixelType t, int w, int h, const halide_device_interface_t* d,
                   FaultHook* f)
    : counter(c), device(d), hook(f) {
  type = t;
  width = w;
  height = h;
  size = bytes();
  // aligned_alloc wants a multiple of the alignment; one more vector of slack is harmless
  // (and on Vulkan holds WholeAllocation::padded(size) bytes).
  const std::size_t padded = (size + 127) / 64 * 64;
  data = std::aligned_alloc(64, padded);
  if (!data)
    throw Error(ErrorCategory::out_of_memory,
                "halide: cannot allocate " + std::to_string(size) + " bytes for a " + shape(t, w, h) + " image");
  buf_ = Halide::Runtime::Buffer<void, 2>(halide_type(t), data, w, h);
  if (device) {
    Call call;
    const int rc = WholeAllocation::needed(device)
                       ? whole_.attach(buf_.raw_buffer(), device, call, hook)
                       : hooked(hook, detail::FaultKind::allocation, halide_error_code_device_malloc_failed, call,
                                [&] { return buf_.device_malloc(device, &call); });
    if (rc != 0) {
      std::free(data);
      check(rc, call, "halide device allocation of " + std::to_string(size) + " bytes (" + shape(t, w, h) + ")");
    }
  }
  counter.add(size);
}

HlBuffer::~HlBuffer() {
  if (whole_.attached()) {
    whole_.release();
  } else if (device) {
    Call call;  // nowhere to report a failure from a destructor; the runtime frees on its own
    buf_.device_free(&call);
  }
  buf_ = Halide::Runtime::Buffer<void, 2>();
  std::free(data);
  counter.remove(size);
}

halide_buffer_t* HlBuffer::in() const {
  if (device && buf_.host_dirty()) {
    Call call;
    const int rc = whole_.attached()
                       ? whole_.to_device(call)
                       : hooked(hook, detail::FaultKind::transfer, halide_error_code_copy_to_device_failed, call,
                                [&] { return buf_.copy_to_device(device, &call); });
    check(rc, call, "halide copy to the device (" + shape(type, width, height) + ")");
  }
  return buf_.raw_buffer();
}

void HlBuffer::to_host() const {
  if (!buf_.device_dirty()) return;
  Call call;
  const int rc = whole_.attached() ? whole_.to_host(call)
                                   : hooked(hook, detail::FaultKind::transfer, halide_error_code_copy_to_host_failed,
                                            call, [&] { return buf_.copy_to_host(&call); });
  check(rc, call, "halide copy to the host (" + shape(type, width, height) + ")");
}

void HlBuffer::host_written() {
  if (!device) return;
  buf_.set_device_dirty(false);
  buf_.set_host_dirty(true);
}

void HlBuffer::swap_storage(HlBuffer& o) {
  std::swap(data, o.data);
  std::swap(buf_, o.buf_);
  whole_.swap(o.whole_);
}

const HlBuffer& hl(const detail::Buffer& b) { return static_cast<const HlBuffer&>(b); }
HlBuffer& hl(detail::Buffer& b) { return static_cast<HlBuffer&>(b); }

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

void check(int rc, const Call& call, const std::string& what) {
  if (rc == 0) return;
  std::string msg = call.message;
  while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
  if (msg.empty()) msg = "(no message)";
  const auto cat = rc == halide_error_code_out_of_memory || rc == halide_error_code_device_malloc_failed
                       ? ErrorCategory::out_of_memory
                       : ErrorCategory::device;
  throw Error(cat, what + " failed (error " + std::to_string(rc) + "): " + msg);
}

int FaultHook::injected(detail::FaultKind kind, detail::FaultPlan::Outcome outcome, int failure, Call& call) {
  if (outcome == detail::FaultPlan::Outcome::lose) {
    lost_.store(true, std::memory_order_relaxed);
    call.message += "the device was lost (injected by the test hook: lose_device)";
  } else {
    call.message += std::string("the ") + detail::to_string(kind) + " failed (injected by the test hook: " +
                    (kind == detail::FaultKind::allocation ? "fail_alloc"
                     : kind == detail::FaultKind::launch   ? "fail_launch"
                                                           : "fail_transfer") +
                    ")";
  }
  return failure;
}

// ---------------------------------------------------------------- the backends

namespace {

// The x86 level Halide's multi-target wrapper picks on this CPU (the same feature tests).
std::string cpu_level() {
#if defined(__aarch64__)
  return "arm-64 (NEON)";  // one target (DAA_HALIDE_CPU_TARGETS), no dispatch
#else
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl"))
    return "avx512_skylake";
  // F16C from CPUID leaf 1 (clang's __builtin_cpu_supports has no "f16c").
  unsigned a = 0, b = 0, c = 0, d = 0;
  const bool f16c = __get_cpuid(1, &a, &b, &c, &d) && (c & bit_F16C);
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && f16c) return "avx2";
  return "x86-64 (sse2)";
#endif
}

// One row per target this build holds.
struct TargetRow {
  Api api;
  const char* name;
  const char* what;  // the API in words
  int priority;
};
// Priorities ("auto"): the GPU targets below the host CPU one and below the hand-written
// backends of the same API (opencl 10, vulkan 5), since on this project's machines the OpenCL
// and Vulkan devices are CPU emulations (PoCL, lavapipe).
constexpr TargetRow kRows[] = {
    {Api::cpu, "halide", "host cpu", 20},
    {Api::opencl, "halide-opencl", "OpenCL", 8},
    {Api::vulkan, "halide-vulkan", "Vulkan", 4},
    {Api::cuda, "halide-cuda", "CUDA", 15},
};

#if DAA_HALIDE_VULKAN
// The Vulkan runtime's allocator settings (HL_VK_ALLOC_CONFIG; defined in the runtime, not in
// HalideRuntimeVulkan.h).
extern "C" void halide_vulkan_set_alloc_config(const char* config);

// Halide 21.0.0's Vulkan allocator hands out VkBuffers smaller than requested (README.md,
// "halide-vulkan": when it splits a free region, the leftover is conformed to the device's
// 64-byte alignment and the requested part loses the difference). Its default settings round
// every leftover up to 64 bytes, which cuts most requests (a 37x23 f32 frame: 3404 -> 3392
// bytes; a uniform buffer of 22 scalars: 88 -> 64, so later scalars read 0). With regions
// rounded to 4 KiB (more than any alignment) a leftover keeps its size, and only a leftover
// below 64 bytes still cuts: WholeAllocation and kernels/halide_gpu_schedule.h make every
// allocation a multiple of 64 bytes so there is none. Fields: maximum pool MB : minimum
// block MB : maximum block MB : maximum blocks : nearest multiple (bytes). A user's own
// HL_VK_ALLOC_CONFIG wins.
constexpr const char* kVulkanAllocConfig = "0:32:0:0:4096";  // 32 MB blocks

// The runtime prints each setting it applies ("Vulkan: Configuring allocator with ...") through
// halide_print; those five lines are dropped, everything else goes to the previous handler.
halide_print_t g_previous_print = nullptr;
void on_halide_print(void* user_context, const char* message) {
  if (std::strncmp(message, "Vulkan: Configuring allocator", 29) == 0) return;
  if (g_previous_print) g_previous_print(user_context, message);
}

void configure_vulkan_allocator() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (std::getenv("HL_VK_ALLOC_CONFIG")) return;
    g_previous_print = halide_set_custom_print(&on_halide_print);
    halide_vulkan_set_alloc_config(kVulkanAllocConfig);
  });
}
#endif

// A GPU target runs here iff its runtime finds a device: a 1x1 device allocation through
// its interface loads the driver (libOpenCL.so, libvulkan.so, libcuda.so), creates the
// context and allocates. Any failure comes back through the error handler as Halide's
// message, never as an abort.
void require_device(const TargetRow& row, const halide_device_interface_t* device) {
  install_error_handler();
#if DAA_HALIDE_VULKAN
  if (row.api == Api::vulkan) configure_vulkan_allocator();
#endif
  Call call;
  Halide::Runtime::Buffer<std::uint8_t, 2> probe(1, 1);
  const int rc = probe.device_malloc(device, &call);
  if (rc == 0) {
    probe.device_free(&call);
    return;
  }
  std::string msg = call.message;
  while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
  throw Error(ErrorCategory::unsupported, std::string("the Halide ") + row.what +
                                              " runtime finds no usable device (error " + std::to_string(rc) +
                                              "): " + (msg.empty() ? "(no message)" : msg));
}

#if DAA_HALIDE_OPENCL
// The OpenCL runtime's context (defined in it; not in HalideRuntimeOpenCL.h).
extern "C" int halide_acquire_cl_context(void* user_context, void** ctx, void** queue, bool create);
extern "C" int halide_release_cl_context(void* user_context);

// The device Halide's OpenCL runtime picked: its queue's device, asked through the OpenCL
// library the runtime loaded (looked up, not linked: libdaa may be built without OpenCL).
bool opencl_device(DeviceInfo& out) {
  void* lib = dlopen("libOpenCL.so.1", RTLD_LAZY | RTLD_NOLOAD);
  if (!lib) lib = dlopen("libOpenCL.so", RTLD_LAZY | RTLD_NOLOAD);
  if (!lib) return false;
  using QueueInfo = int (*)(void*, unsigned, std::size_t, void*, std::size_t*);
  using DevInfo = int (*)(void*, unsigned, std::size_t, void*, std::size_t*);
  auto queue_info = reinterpret_cast<QueueInfo>(dlsym(lib, "clGetCommandQueueInfo"));
  auto dev_info = reinterpret_cast<DevInfo>(dlsym(lib, "clGetDeviceInfo"));
  bool ok = false;
  void *ctx = nullptr, *queue = nullptr;
  Call call;
  if (queue_info && dev_info && halide_acquire_cl_context(&call, &ctx, &queue, true) == 0) {
    void* dev = nullptr;
    if (queue && queue_info(queue, 0x1091 /* CL_QUEUE_DEVICE */, sizeof dev, &dev, nullptr) == 0 && dev) {
      auto text = [&](unsigned what) {
        char buf[256] = {};
        return dev_info(dev, what, sizeof buf - 1, buf, nullptr) == 0 ? std::string(buf) : std::string();
      };
      std::uint64_t type = 0;
      dev_info(dev, 0x1000 /* CL_DEVICE_TYPE */, sizeof type, &type, nullptr);
      out.name = text(0x102B /* CL_DEVICE_NAME */) + " (Halide AOT, OpenCL)";
      out.vendor = text(0x102C /* CL_DEVICE_VENDOR */);
      out.driver = "Halide 21.0.0, OpenCL driver " + text(0x102D /* CL_DRIVER_VERSION */);
      out.type = (type & 4) ? "gpu" : (type & 2) ? "cpu" : (type & 8) ? "accelerator" : "other";
      ok = true;
    }
    halide_release_cl_context(&call);
  }
  dlclose(lib);
  return ok;
}
#endif

DeviceInfo info(const TargetRow& row) {
  if (row.api == Api::cpu) return {"host cpu (Halide AOT, " + cpu_level() + ")", "", "Halide 21.0.0", "cpu"};
  DeviceInfo d{std::string(row.what) + " device (Halide AOT, its runtime's default device)", "", "Halide 21.0.0",
               "gpu"};
#if DAA_HALIDE_OPENCL
  if (row.api == Api::opencl) opencl_device(d);
#endif
  return d;
}

class HalideBackend final : public detail::Backend {
 public:
  HalideBackend(const TargetRow& row, const Pipelines& pl, K4Path k4, std::unique_ptr<FaultHook> hook)
      : row_(row), pl_(pl), device_(device_interface(pl)), k4_(k4), hook_(std::move(hook)) {
    install_error_handler();
  }

  std::string name() const override { return row_.name; }
  DeviceInfo device() const override { return info(row_); }
  bool usable() const override { return !hook_ || !hook_->lost(); }
  detail::FaultPlan* faults() override { return hook_ ? &hook_->plan() : nullptr; }

  std::unique_ptr<detail::Buffer> allocate(PixelType type, int width, int height) override {
    return std::make_unique<HlBuffer>(memory_, type, width, height, device_, hook_.get());
  }
  void upload(ConstImageView src, detail::Buffer& dst) override {
    copy_image(src, hl(dst).view());
    hl(dst).host_written();  // the next pipeline that reads it copies it to the device
  }
  void download(const detail::Buffer& src, ImageView dst) override {
    hl(src).to_host();
    copy_image(hl(src).view(), dst);
  }

  void morph(const detail::Buffer& in, detail::Buffer& bright, detail::Buffer& dark, const MorphParams& p) override {
    launch_morph(pl_, hook_.get(), hl(in), hl(bright), hl(dark), p);
  }
  std::vector<detail::RawCandidate> select(const detail::Buffer& response, const detail::Buffer* mask,
                                           const detail::SelectArgs& args) override {
    return launch_select(pl_, hook_.get(), memory_, hl(response), mask ? &hl(*mask) : nullptr, args);
  }
  std::shared_ptr<const void> make_fit_plan(std::shared_ptr<const detail::FitTemplates> t) override {
    return halide::make_fit_plan(*t);
  }
  std::vector<Fit> fit(const detail::Buffer& frame, std::span<const Point> at, const detail::FitTemplates& t,
                       const void* plan) override {
    return launch_fit(pl_, hook_.get(), hl(frame), at, t, *static_cast<const FitPlan*>(plan));
  }
  void horn_schunck(const detail::Buffer& i1, const detail::Buffer& i2, detail::Buffer& u, detail::Buffer& v,
                    const detail::FlowArgs& args) override {
    launch_horn_schunck(pl_, hook_.get(), memory_, flow_scratch_, hl(i1), hl(i2), hl(u), hl(v), args, k4_);
  }

  // K5's steps (the host runs the pyramid on them: host/src/pyramid_flow.cpp).
  std::pair<double, double> pyramid_range(const detail::Buffer& i1, const detail::Buffer& i2) override {
    return launch_pyramid_range(pl_, hook_.get(), pyramid_scratch_, hl(i1), hl(i2));
  }
  void pyramid_normalise(const detail::Buffer& in, detail::Buffer& out, double lo, double hi) override {
    launch_pyramid_normalise(pl_, hook_.get(), hl(in), hl(out), lo, hi);
  }
  void pyramid_blur(const detail::Buffer& in, detail::Buffer& tmp, detail::Buffer& out,
                    std::span<const double> weights) override {
    launch_pyramid_blur(pl_, hook_.get(), pyramid_scratch_, hl(in), hl(tmp), hl(out), weights);
  }
  void pyramid_reduce(const detail::Buffer& in, detail::Buffer& out) override {
    launch_pyramid_reduce(pl_, hook_.get(), hl(in), hl(out));
  }
  void pyramid_prolong(const detail::Buffer& coarse, detail::Buffer& fine) override {
    launch_pyramid_prolong(pl_, hook_.get(), hl(coarse), hl(fine));
  }
  void pyramid_gradient(const detail::Buffer& b, detail::Buffer& bx, detail::Buffer& by) override {
    launch_pyramid_gradient(pl_, hook_.get(), hl(b), hl(bx), hl(by));
  }
  void pyramid_warp(const detail::Buffer& a, const detail::Buffer& b, const detail::Buffer& bx,
                    const detail::Buffer& by, const detail::Buffer& u, const detail::Buffer& v, detail::Buffer& ix,
                    detail::Buffer& iy, detail::Buffer& it) override {
    launch_pyramid_warp(pl_, hook_.get(), hl(a), hl(b), hl(bx), hl(by), hl(u), hl(v), hl(ix), hl(iy), hl(it));
  }
  void pyramid_sweeps(const detail::Buffer& ix, const detail::Buffer& iy, const detail::Buffer& it, detail::Buffer& u,
                      detail::Buffer& v, detail::Buffer* /*next_u*/, detail::Buffer* /*next_v*/,
                      const FlowParams& params) override {
    launch_pyramid_sweeps(pl_, hook_.get(), pyramid_scratch_, hl(ix), hl(iy), hl(it), hl(u), hl(v), params, k4_);
  }
  void pyramid_magnitude(const detail::Buffer& u, const detail::Buffer& v, detail::Buffer* magnitude,
                         detail::Buffer* mask, double tau) override {
    launch_pyramid_magnitude(hl(u), hl(v), magnitude, mask, tau);
  }

 private:
  const TargetRow& row_;
  const Pipelines& pl_;
  const halide_device_interface_t* device_;
  K4Path k4_;
  std::unique_ptr<FaultHook> hook_;  // GPU targets (null: the host CPU); before the buffers using it
  std::unique_ptr<FlowScratch> flow_scratch_;
  PyramidScratch pyramid_scratch_{memory_};
};

}  // namespace

namespace testing {

void call_pipeline_with_bad_argument(const std::string& backend) {
  for (const TargetRow& row : kRows) {
    if (backend != row.name) continue;
    const Pipelines* pl = pipelines(row.api);
    if (!pl) throw Error(ErrorCategory::unsupported, "backend '" + backend + "' is not built");
    const halide_device_interface_t* device = device_interface(*pl);
    if (device) require_device(row, device);
    install_error_handler();
    detail::MemoryCounter memory;
    HlBuffer in(memory, PixelType::u8, 1, 1, device, nullptr), b(memory, PixelType::u8, 1, 1, device, nullptr),
        d(memory, PixelType::u8, 1, 1, device, nullptr);
    in.host_written();
    MorphParams p;
    p.w = 0;  // below the generator's minimum 1; the host's validation is bypassed here
    launch_morph(*pl, nullptr, in, b, d, p);
    return;
  }
  throw Error(ErrorCategory::invalid_argument, "backend = '" + backend + "' is not a Halide backend");
}
}  // namespace testing

std::vector<detail::BackendEntry> registry_entries() {
  std::vector<detail::BackendEntry> out;
  for (const TargetRow& row : kRows) {
    const Pipelines* pl = pipelines(row.api);
    if (!pl) continue;  // not built (DAA_HALIDE_GPU_APIS)
    detail::BackendEntry e;
    e.name = row.name;
    e.priority = row.priority;
    e.probe = [&row, pl] {
      if (const auto* device = device_interface(*pl)) require_device(row, device);
      return std::vector<DeviceInfo>{info(row)};
    };
    // "auto" is the default, run by the plain row; the harness adds the forced paths (on a
    // GPU target auto is fused, and untiled is one sweep per call, so only "untiled" differs).
    const bool gpu = row.api != Api::cpu;
    e.options = {{"k4", "K4",
                  gpu ? std::vector<std::string>{"untiled"} : std::vector<std::string>{"fused", "untiled", "single"},
                  "K4 path: auto (default: fused tiles, on the host CPU from 1 Mpixel), fused tiles, untiled "
                  "(full-image passes; on the host CPU the colour orders 4 sweeps per call), or single (one "
                  "full-image sweep per call)"}};
    // The test-only fault hook (backends/faults.h) on the GPU targets, whose device
    // allocations, copies and launches a driver can fail. The host CPU row declares none: it
    // has no device memory and no transfers to fail, no device to lose, and a pipeline call
    // there is a function call on the host's threads (it fails only as host code does: an
    // argument, host memory). Its launchers are the GPU rows' own code, so the error path an
    // injected launch fault takes is tested there; a CPU fail_launch would add nothing, and
    // options that inject nothing (fail_alloc, fail_transfer) would mislead.
    if (gpu)
      for (auto& spec : detail::fault_options()) e.options.push_back(std::move(spec));
    e.open = [&row, pl, gpu](const std::string& selector,
                             const detail::OpenOptions& o) -> std::unique_ptr<detail::Backend> {
      detail::pick_device(row.name, {gpu ? "gpu" : "cpu"}, 0, selector);
      const std::string k4 = o.choice("k4", {"auto", "fused", "untiled", "single"}, "auto");
      const K4Path path = k4 == "fused"     ? K4Path::fused
                          : k4 == "untiled" ? K4Path::untiled
                          : k4 == "single"  ? K4Path::single
                                            : K4Path::automatic;
      auto hook = gpu ? std::make_unique<FaultHook>(detail::FaultPlan(o)) : nullptr;
      if (const auto* device = device_interface(*pl)) require_device(row, device);
      return std::make_unique<HalideBackend>(row, *pl, path, std::move(hook));
    };
    out.push_back(std::move(e));
  }
  return out;
}

}  // namespace daa::halide
