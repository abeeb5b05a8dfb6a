// backends/opencl/opencl_runtime.cpp - devices, context/queue, program cache, buffers, errors.
#include "backends/opencl/opencl_runtime.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace daa::opencl {

namespace {
std::atomic<int> g_source_builds{0}, g_binary_loads{0}, g_memory_hits{0};

std::string platform_string(cl_platform_id p, cl_platform_info what) {
  std::size_t n = 0;
  if (clGetPlatformInfo(p, what, 0, nullptr, &n) != CL_SUCCESS || n == 0) return "";
  std::string s(n, '\0');
  clGetPlatformInfo(p, what, n, s.data(), nullptr);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

std::string device_string(cl_device_id d, cl_device_info what) {
  std::size_t n = 0;
  if (clGetDeviceInfo(d, what, 0, nullptr, &n) != CL_SUCCESS || n == 0) return "";
  std::string s(n, '\0');
  clGetDeviceInfo(d, what, n, s.data(), nullptr);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

template <class T>
T device_value(cl_device_id d, cl_device_info what) {
  T v{};
  clGetDeviceInfo(d, what, sizeof(T), &v, nullptr);
  return v;
}

// FNV-1a: names the cache file; the full key is stored inside it and compared on load.
std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

}  // namespace

const char* error_name(cl_int err) {
  switch (err) {
// clang-format off
#define DAA_CL_ERR(e) \
  case e: return #e;
    DAA_CL_ERR(CL_SUCCESS) DAA_CL_ERR(CL_DEVICE_NOT_FOUND) DAA_CL_ERR(CL_DEVICE_NOT_AVAILABLE)
    DAA_CL_ERR(CL_COMPILER_NOT_AVAILABLE) DAA_CL_ERR(CL_MEM_OBJECT_ALLOCATION_FAILURE) DAA_CL_ERR(CL_OUT_OF_RESOURCES)
    DAA_CL_ERR(CL_OUT_OF_HOST_MEMORY) DAA_CL_ERR(CL_BUILD_PROGRAM_FAILURE) DAA_CL_ERR(CL_INVALID_VALUE)
    DAA_CL_ERR(CL_INVALID_DEVICE) DAA_CL_ERR(CL_INVALID_CONTEXT) DAA_CL_ERR(CL_INVALID_MEM_OBJECT)
    DAA_CL_ERR(CL_INVALID_BINARY) DAA_CL_ERR(CL_INVALID_BUILD_OPTIONS) DAA_CL_ERR(CL_INVALID_PROGRAM)
    DAA_CL_ERR(CL_INVALID_KERNEL_NAME) DAA_CL_ERR(CL_INVALID_KERNEL) DAA_CL_ERR(CL_INVALID_ARG_INDEX)
    DAA_CL_ERR(CL_INVALID_ARG_VALUE) DAA_CL_ERR(CL_INVALID_ARG_SIZE) DAA_CL_ERR(CL_INVALID_KERNEL_ARGS)
    DAA_CL_ERR(CL_INVALID_WORK_DIMENSION) DAA_CL_ERR(CL_INVALID_WORK_GROUP_SIZE) DAA_CL_ERR(CL_INVALID_WORK_ITEM_SIZE)
    DAA_CL_ERR(CL_INVALID_GLOBAL_OFFSET) DAA_CL_ERR(CL_INVALID_BUFFER_SIZE) DAA_CL_ERR(CL_INVALID_GLOBAL_WORK_SIZE)
    DAA_CL_ERR(CL_INVALID_PLATFORM) DAA_CL_ERR(CL_INVALID_COMMAND_QUEUE) DAA_CL_ERR(CL_MAP_FAILURE)
    DAA_CL_ERR(CL_INVALID_OPERATION) DAA_CL_ERR(CL_INVALID_EVENT)
#undef DAA_CL_ERR
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR";
    default: return "CL error";
      // clang-format on
  }
}

void check(cl_int err, const std::string& what) {
  if (err == CL_SUCCESS) return;
  const std::string msg = what + " failed: " + error_name(err) + " (" + std::to_string(err) + ")";
  if (err == CL_MEM_OBJECT_ALLOCATION_FAILURE || err == CL_OUT_OF_RESOURCES || err == CL_OUT_OF_HOST_MEMORY ||
      err == CL_INVALID_BUFFER_SIZE)
    throw Error(ErrorCategory::out_of_memory, "opencl: " + msg);
  throw Error(ErrorCategory::device, "opencl: " + msg);
}

std::string DeviceDesc::type_name() const {
  if (type & CL_DEVICE_TYPE_GPU) return "gpu";
  if (type & CL_DEVICE_TYPE_CPU) return "cpu";
  if (type & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
  return "other";
}

ProgramCacheStats program_cache_stats() {
  return {g_source_builds.load(), g_binary_loads.load(), g_memory_hits.load()};
}

std::string cache_dir() {
  if (const char* d = std::getenv("DAA_CACHE_DIR"); d && *d) return d;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::string(x) + "/daa";
  if (const char* h = std::getenv("HOME"); h && *h) return std::string(h) + "/.cache/daa";
  return "";
}

void prepare_environment() {
  static const bool done = [] {
    if (!std::getenv("POCL_CACHE_DIR")) {
      const std::string dir = cache_dir();
      if (!dir.empty()) {
        std::error_code ec;
        std::filesystem::create_directories(dir + "/pocl", ec);
        if (!ec) setenv("POCL_CACHE_DIR", (dir + "/pocl").c_str(), 0);
      }
    }
    return true;
  }();
  (void)done;
}

std::vector<DeviceDesc> enumerate_devices() {
  prepare_environment();
  cl_uint np = 0;
  const cl_int err = clGetPlatformIDs(0, nullptr, &np);
  if (err != CL_SUCCESS || np == 0)
    throw Error(ErrorCategory::unsupported, std::string("no OpenCL platform found (clGetPlatformIDs: ") +
                                                error_name(err) + ", " + std::to_string(np) +
                                                " platforms; is an ICD such as pocl-opencl-icd installed?)");
  std::vector<cl_platform_id> platforms(np);
  clGetPlatformIDs(np, platforms.data(), nullptr);
  std::vector<DeviceDesc> out;
  std::string found;
  for (cl_platform_id p : platforms) {
    const std::string pname = platform_string(p, CL_PLATFORM_NAME);
    cl_uint nd = 0;
    if (clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, 0, nullptr, &nd) != CL_SUCCESS) nd = 0;
    found += (found.empty() ? "" : ", ") + ("'" + pname + "' with " + std::to_string(nd) + " devices");
    if (nd == 0) continue;
    std::vector<cl_device_id> ids(nd);
    clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, nd, ids.data(), nullptr);
    for (cl_device_id d : ids) {
      DeviceDesc dd;
      dd.platform = p;
      dd.id = d;
      dd.platform_name = pname;
      dd.name = device_string(d, CL_DEVICE_NAME);
      dd.vendor = device_string(d, CL_DEVICE_VENDOR);
      dd.driver = device_string(d, CL_DRIVER_VERSION);
      dd.version = device_string(d, CL_DEVICE_VERSION);
      dd.type = device_value<cl_device_type>(d, CL_DEVICE_TYPE);
      dd.max_work_group = std::max<std::size_t>(1, device_value<std::size_t>(d, CL_DEVICE_MAX_WORK_GROUP_SIZE));
      clGetDeviceInfo(d, CL_DEVICE_MAX_WORK_ITEM_SIZES, sizeof(dd.max_item), dd.max_item, nullptr);
      dd.local_mem = device_value<cl_ulong>(d, CL_DEVICE_LOCAL_MEM_SIZE);
      dd.max_alloc = device_value<cl_ulong>(d, CL_DEVICE_MAX_MEM_ALLOC_SIZE);
      dd.global_mem = device_value<cl_ulong>(d, CL_DEVICE_GLOBAL_MEM_SIZE);
      dd.compute_units = std::max<cl_uint>(1, device_value<cl_uint>(d, CL_DEVICE_MAX_COMPUTE_UNITS));
      out.push_back(std::move(dd));
    }
  }
  if (out.empty()) throw Error(ErrorCategory::unsupported, "no OpenCL device found (platforms: " + found + ")");
  return out;
}

DeviceDesc select_device(const std::vector<DeviceDesc>& devices, const std::string& selector) {
  std::vector<std::string> names;
  std::size_t preferred = devices.size();  // the first GPU, else the first device
  for (std::size_t i = 0; i < devices.size(); ++i) {
    names.push_back(devices[i].name);
    if (preferred == devices.size() && (devices[i].type & CL_DEVICE_TYPE_GPU)) preferred = i;
  }
  return devices[detail::pick_device("opencl", names, preferred == devices.size() ? 0 : preferred, selector)];
}

// ---------------------------------------------------------------- buffers

DeviceMemory::DeviceMemory(cl_context ctx, std::size_t bytes, detail::MemoryCounter& counter, cl_mem_flags flags,
                           detail::FaultPlan* faults) {
  cl_int err = CL_MEM_OBJECT_ALLOCATION_FAILURE;  // what an injected fault returns
  if (!faults || faults->next(detail::FaultKind::allocation) == detail::FaultPlan::Outcome::run)
    mem_ = clCreateBuffer(ctx, flags, std::max<std::size_t>(bytes, 1), nullptr, &err);
  check(err, "clCreateBuffer(" + std::to_string(bytes) + " bytes)");
  bytes_ = bytes;
  counter_ = &counter;
  counter_->add(bytes_);
}

DeviceMemory& DeviceMemory::operator=(DeviceMemory&& o) noexcept {
  if (this != &o) {
    reset();
    mem_ = o.mem_;
    bytes_ = o.bytes_;
    counter_ = o.counter_;
    o.mem_ = nullptr;
    o.bytes_ = 0;
    o.counter_ = nullptr;
  }
  return *this;
}

void DeviceMemory::reset() {
  if (mem_) {
    clReleaseMemObject(mem_);
    if (counter_) counter_->remove(bytes_);
  }
  mem_ = nullptr;
  bytes_ = 0;
  counter_ = nullptr;
}

// ---------------------------------------------------------------- runtime

Runtime::Runtime(DeviceDesc device, Tuning tuning)
    : device_(std::move(device)), tuning_(std::move(tuning)), faults_(tuning_.faults) {
  cl_int err = CL_SUCCESS;
  const cl_context_properties props[] = {CL_CONTEXT_PLATFORM, reinterpret_cast<cl_context_properties>(device_.platform),
                                         0};
  context_ = clCreateContext(props, 1, &device_.id, nullptr, nullptr, &err);
  check(err, "clCreateContext on '" + device_.name + "'");
  queue_ = clCreateCommandQueue(context_, device_.id, 0, &err);
  if (err != CL_SUCCESS) {
    clReleaseContext(context_);
    check(err, "clCreateCommandQueue on '" + device_.name + "'");
  }
  transfer_queue_ = clCreateCommandQueue(context_, device_.id, 0, &err);
  if (err != CL_SUCCESS) {
    clReleaseCommandQueue(queue_);
    clReleaseContext(context_);
    check(err, "clCreateCommandQueue(transfers) on '" + device_.name + "'");
  }
  max_alloc_ = static_cast<std::size_t>(device_.max_alloc);
  // A small artificial allocation limit (a test's option) exercises the host's splitting.
  if (tuning_.max_alloc_bytes > 0 && tuning_.max_alloc_bytes < max_alloc_) max_alloc_ = tuning_.max_alloc_bytes;
}

DeviceMemory Runtime::image_memory(std::size_t bytes, detail::MemoryCounter& counter, const std::string& what,
                                   cl_mem_flags flags) const {
  if (bytes > max_alloc_)
    throw Error(ErrorCategory::out_of_memory, "opencl: " + what + " of " + std::to_string(bytes) +
                                                  " bytes exceeds the device's largest allocation of " +
                                                  std::to_string(max_alloc_) + " bytes on '" + device_.name + "'");
  return DeviceMemory(context_, bytes, counter, flags, &faults_);
}

Runtime::~Runtime() {
  for (auto& [k, v] : kernels_) clReleaseKernel(v);
  for (auto& [k, v] : programs_) clReleaseProgram(v);
  if (transfer_queue_) {
    clFinish(transfer_queue_);
    clReleaseCommandQueue(transfer_queue_);
  }
  if (queue_) {
    clFinish(queue_);
    clReleaseCommandQueue(queue_);
  }
  if (context_) clReleaseContext(context_);
}

cl_program Runtime::program(const EmbeddedSource& source, const std::string& kernel_options) {
  // -w: PoCL's clang prints "N warnings generated." on stderr for an ABI note on every
  // 16-lane float builtin on a CPU without AVX-512 (its builtins, not our source); the
  // kernels' own warnings are checked by the opencl_kernels_compile_clean test.
  const std::string options = kernel_options + " -w";
  // Cache key (DESIGN): platform, device, driver version, source hash, build options.
  const std::string key =
      device_.platform_name + "|" + device_.name + "|" + device_.driver + "|" + source.hash + "|" + options;
  if (auto it = programs_.find(key); it != programs_.end()) {
    ++g_memory_hits;
    return it->second;
  }
  const std::string dir = cache_dir().empty() ? "" : cache_dir() + "/opencl";
  std::ostringstream fname;
  fname << std::hex << fnv1a(key) << ".bin";
  const std::string path = dir.empty() ? "" : dir + "/" + fname.str();

  cl_program prog = nullptr;
  cl_int err = CL_SUCCESS;
  // 1. The disk cache: [key length][key][binary]; a stale or foreign file is ignored.
  if (!path.empty()) {
    std::ifstream f(path, std::ios::binary);
    std::uint64_t klen = 0;
    if (f && f.read(reinterpret_cast<char*>(&klen), sizeof(klen)) && klen == key.size()) {
      std::string k(klen, '\0');
      std::vector<unsigned char> bin;
      if (f.read(k.data(), static_cast<std::streamsize>(klen)) && k == key)
        bin.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
      if (!bin.empty()) {
        const unsigned char* bp = bin.data();
        const std::size_t bl = bin.size();
        cl_int status = CL_SUCCESS;
        prog = clCreateProgramWithBinary(context_, 1, &device_.id, &bl, &bp, &status, &err);
        if (err == CL_SUCCESS && status == CL_SUCCESS &&
            clBuildProgram(prog, 1, &device_.id, options.c_str(), nullptr, nullptr) == CL_SUCCESS) {
          ++g_binary_loads;
        } else {
          if (prog) clReleaseProgram(prog);
          prog = nullptr;
        }
      }
    }
  }
  // 2. Compile from the embedded source.
  if (!prog) {
    const char* text = source.text;
    const std::size_t len = source.length;
    prog = clCreateProgramWithSource(context_, 1, &text, &len, &err);
    check(err, "clCreateProgramWithSource");
    err = clBuildProgram(prog, 1, &device_.id, options.c_str(), nullptr, nullptr);
    if (err != CL_SUCCESS) {
      std::size_t n = 0;
      clGetProgramBuildInfo(prog, device_.id, CL_PROGRAM_BUILD_LOG, 0, nullptr, &n);
      std::string log(n, '\0');
      if (n) clGetProgramBuildInfo(prog, device_.id, CL_PROGRAM_BUILD_LOG, n, log.data(), nullptr);
      clReleaseProgram(prog);
      throw Error(ErrorCategory::device, std::string("opencl: building ") + source.name + " with '" + options +
                                             "' on '" + device_.name + "' failed (" + error_name(err) +
                                             "); build log:\n" + log);
    }
    ++g_source_builds;
    // Store the binary for the next process (best effort: a read-only cache only costs time).
    if (!path.empty()) {
      std::size_t bl = 0;
      if (clGetProgramInfo(prog, CL_PROGRAM_BINARY_SIZES, sizeof(bl), &bl, nullptr) == CL_SUCCESS && bl > 0) {
        std::vector<unsigned char> bin(bl);
        unsigned char* bp = bin.data();
        if (clGetProgramInfo(prog, CL_PROGRAM_BINARIES, sizeof(bp), &bp, nullptr) == CL_SUCCESS) {
          std::error_code ec;
          std::filesystem::create_directories(dir, ec);
          const std::string tmp = path + ".tmp" + std::to_string(reinterpret_cast<std::uintptr_t>(this));
          {
            std::ofstream f(tmp, std::ios::binary);
            const std::uint64_t klen = key.size();
            f.write(reinterpret_cast<const char*>(&klen), sizeof(klen));
            f.write(key.data(), static_cast<std::streamsize>(key.size()));
            f.write(reinterpret_cast<const char*>(bin.data()), static_cast<std::streamsize>(bin.size()));
          }
          std::filesystem::rename(tmp, path, ec);  // atomic: concurrent processes never see half a file
          if (ec) std::filesystem::remove(tmp, ec);
        }
      }
    }
  }
  programs_.emplace(key, prog);
  return prog;
}

cl_kernel Runtime::kernel(const EmbeddedSource& source, const std::string& options, const char* name) {
  const std::string key = std::string(source.hash) + "|" + options + "|" + name;
  if (auto it = kernels_.find(key); it != kernels_.end()) return it->second;
  cl_program prog = program(source, options);
  cl_int err = CL_SUCCESS;
  cl_kernel k = clCreateKernel(prog, name, &err);
  check(err, std::string("clCreateKernel(") + name + ")");
  kernels_.emplace(key, k);
  return k;
}

std::size_t Runtime::kernel_work_group(cl_kernel k) const {
  std::size_t n = 0;
  if (clGetKernelWorkGroupInfo(k, device_.id, CL_KERNEL_WORK_GROUP_SIZE, sizeof(n), &n, nullptr) != CL_SUCCESS ||
      n == 0)
    n = device_.max_work_group;
  return std::min(n, device_.max_work_group);
}

void Runtime::launch(cl_kernel k, int dims, const std::size_t* global, const std::size_t* local, const char* what) {
  std::size_t g[3] = {1, 1, 1};
  for (int i = 0; i < dims; ++i) g[i] = local ? (global[i] + local[i] - 1) / local[i] * local[i] : global[i];
  cl_int err = CL_SUCCESS;
  switch (faults_.next(detail::FaultKind::launch)) {  // the test hook: as a failing driver answers
    case detail::FaultPlan::Outcome::run:
      err = clEnqueueNDRangeKernel(queue_, k, static_cast<cl_uint>(dims), nullptr, g, local, 0, nullptr, nullptr);
      break;
    case detail::FaultPlan::Outcome::fail:
      err = CL_OUT_OF_RESOURCES;
      break;
    case detail::FaultPlan::Outcome::lose:
      err = CL_INVALID_COMMAND_QUEUE;  // a reset GPU's queue
      break;
  }
  if (err == CL_INVALID_COMMAND_QUEUE || err == CL_INVALID_CONTEXT || err == CL_DEVICE_NOT_AVAILABLE) lost_ = true;
  check(err, std::string("clEnqueueNDRangeKernel(") + what + ")");
}

void Runtime::finish() {
  // An error here is a command that failed on the device after it was queued (a crashed or
  // reset GPU): the queue's state is unknown from now on, so the context counts as lost.
  const cl_int err = clFinish(queue_);
  if (err != CL_SUCCESS) {
    lost_ = true;
    throw Error(ErrorCategory::device, std::string("opencl: the device '") + device_.name +
                                           "' failed while running queued work (clFinish: " + error_name(err) +
                                           "); the context is lost, open a new one");
  }
}

}  // namespace daa::opencl
