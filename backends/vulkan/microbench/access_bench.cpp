// backends/vulkan/microbench/access_bench.cpp - storage-buffer access cost on a Vulkan
// device (lavapipe here) against OpenCL (PoCL) on the same cores: copies and a 5-point
// stencil over a 4096 x 4096 float image, with one scalar access per pixel, one vec4 access
// per 4 pixels, and runs of 16 pixels per invocation (scalar or vec4 accesses). Not part of
// the library or the tests: `cmake --build build --target daa_vk_access_bench`, then
// `build/backends/vulkan/daa_vk_access_bench [repetitions]` (try LP_NATIVE_VECTOR_WIDTH=
// 128/256/512). Results and their reading: backends/vulkan/README.md, "Why lavapipe is
// slower than PoCL". GLSL is compiled at run time by glslangValidator (DAA_GLSLANG).
#include <CL/cl.h>
#include <vulkan/vulkan.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

constexpr int kW = 4096, kH = 4096, kN = kW * kH;

void vk_check(VkResult r, const char* what) {
  if (r != VK_SUCCESS) throw std::runtime_error(std::string(what) + " failed: " + std::to_string(r));
}
void cl_check(cl_int r, const char* what) {
  if (r != CL_SUCCESS) throw std::runtime_error(std::string(what) + " failed: " + std::to_string(r));
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// ---- kernels: every variant reads in[] and writes out[] (floats, row stride kW)

// GLSL body per variant; `S` is a scalar float[] view, `V` a vec4[] view of the same buffer.
struct Variant {
  const char* name;
  const char* what;    // accesses per pixel
  int per_invocation;  // pixels
  const char* glsl;    // main() body
};

const char* kGlslHead = R"(#version 450
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer InS { float s_in[]; };
layout(std430, binding = 1) writeonly buffer OutS { float s_out[]; };
layout(std430, binding = 2) readonly buffer InV { vec4 v_in[]; };
layout(std430, binding = 3) writeonly buffer OutV { vec4 v_out[]; };
layout(push_constant) uniform P { int w; int h; } pc;
float at(int x, int y) { return s_in[clamp(y, 0, pc.h - 1) * pc.w + clamp(x, 0, pc.w - 1)]; }
void main() {
  const int id = int(gl_GlobalInvocationID.x);
)";

const Variant kVariants[] = {
    {"copy, 1 px/inv, scalar", "2", 1, "s_out[id] = s_in[id];"},
    {"copy, 4 px/inv, vec4", "0.5", 4, "v_out[id] = v_in[id];"},
    {"copy, 16 px/inv, scalar", "2", 16,
     "[[unroll]] for (int k = 0; k < 16; ++k) s_out[16 * id + k] = s_in[16 * id + k];"},
    {"copy, 16 px/inv, vec4", "0.5", 16,
     "[[unroll]] for (int k = 0; k < 4; ++k) v_out[4 * id + k] = v_in[4 * id + k];"},
    {"stencil, 1 px/inv, scalar", "6", 1,
     "const int x = id % pc.w, y = id / pc.w;\n"
     "s_out[id] = at(x, y) + at(x - 1, y) + at(x + 1, y) + at(x, y - 1) + at(x, y + 1);"},
    {"stencil, 16 px/inv, scalar", "4.4", 16,
     "const int x0 = 16 * (id % (pc.w / 16)), y = id / (pc.w / 16);\n"
     "float r[3][18];\n"
     "[[unroll]] for (int j = 0; j < 3; ++j) [[unroll]] for (int k = 0; k < 18; ++k) r[j][k] = at(x0 - 1 + k, y - 1 + "
     "j);\n"
     "[[unroll]] for (int k = 0; k < 16; ++k)\n"
     "  s_out[y * pc.w + x0 + k] = r[1][k + 1] + r[1][k] + r[1][k + 2] + r[0][k + 1] + r[2][k + 1];"},
    {"stencil, 16 px/inv, vec4", "1.4", 16,
     "const int x0 = 16 * (id % (pc.w / 16)), y = id / (pc.w / 16), lastb = pc.w / 4 - 1;\n"
     "vec4 r[3][6];\n"
     "[[unroll]] for (int j = 0; j < 3; ++j) {\n"
     "  const int yy = clamp(y - 1 + j, 0, pc.h - 1);\n"
     "  [[unroll]] for (int b = 0; b < 6; ++b) r[j][b] = v_in[yy * pc.w / 4 + clamp(x0 / 4 - 1 + b, 0, lastb)];\n"
     "}\n"
     "[[unroll]] for (int b = 0; b < 4; ++b) {\n"
     "  const ivec4 x = ivec4(x0 + 4 * b) + ivec4(0, 1, 2, 3);\n"
     "  const vec4 c = r[1][b + 1];\n"
     "  const vec4 l = mix(vec4(r[1][b].w, c.xyz), c, equal(x, ivec4(0)));\n"
     "  const vec4 rt = mix(vec4(c.yzw, r[1][b + 2].x), c, equal(x, ivec4(pc.w - 1)));\n"
     "  v_out[y * pc.w / 4 + x0 / 4 + b] = c + l + rt + r[0][b + 1] + r[2][b + 1];\n"
     "}"},
};

const char* kOpenCl = R"(
__kernel void copy1(__global const float* in, __global float* out) { size_t i = get_global_id(0); out[i] = in[i]; }
__kernel void copy4(__global const float4* in, __global float4* out) { size_t i = get_global_id(0); out[i] = in[i]; }
float at(__global const float* in, int x, int y, int w, int h) { return in[clamp(y, 0, h - 1) * w + clamp(x, 0, w - 1)]; }
__kernel void stencil1(__global const float* in, __global float* out, int w, int h) {
  int x = get_global_id(0), y = get_global_id(1);
  out[y * w + x] = at(in, x, y, w, h) + at(in, x - 1, y, w, h) + at(in, x + 1, y, w, h) + at(in, x, y - 1, w, h) + at(in, x, y + 1, w, h);
}
)";

// ---- Vulkan

struct Vk {
  VkInstance instance{};
  VkPhysicalDevice phys{};
  VkDevice device{};
  VkQueue queue{};
  uint32_t family = 0;
  VkBuffer in{}, out{};
  VkDeviceMemory in_mem{}, out_mem{};
  VkDescriptorSetLayout set_layout{};
  VkPipelineLayout layout{};
  VkDescriptorPool pool{};
  VkDescriptorSet set{};
  VkCommandPool cmd_pool{};
  VkCommandBuffer cmd{};
  VkFence fence{};
  std::string name;

  Vk() {
    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.apiVersion = VK_API_VERSION_1_1;
    VkInstanceCreateInfo ici{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    ici.pApplicationInfo = &app;
    vk_check(vkCreateInstance(&ici, nullptr, &instance), "vkCreateInstance");
    uint32_t n = 0;
    vkEnumeratePhysicalDevices(instance, &n, nullptr);
    if (n == 0) throw std::runtime_error("no Vulkan device");
    std::vector<VkPhysicalDevice> devs(n);
    vkEnumeratePhysicalDevices(instance, &n, devs.data());
    phys = devs[0];
    VkPhysicalDeviceProperties props;
    vkGetPhysicalDeviceProperties(phys, &props);
    name = props.deviceName;
    uint32_t nf = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(phys, &nf, nullptr);
    std::vector<VkQueueFamilyProperties> fams(nf);
    vkGetPhysicalDeviceQueueFamilyProperties(phys, &nf, fams.data());
    while (family < nf && !(fams[family].queueFlags & VK_QUEUE_COMPUTE_BIT)) ++family;
    const float prio = 1.0f;
    VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    qci.queueFamilyIndex = family;
    qci.queueCount = 1;
    qci.pQueuePriorities = &prio;
    VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    vk_check(vkCreateDevice(phys, &dci, nullptr, &device), "vkCreateDevice");
    vkGetDeviceQueue(device, family, 0, &queue);
    make_buffer(in, in_mem);
    make_buffer(out, out_mem);
    void* p = nullptr;
    vk_check(vkMapMemory(device, in_mem, 0, VK_WHOLE_SIZE, 0, &p), "vkMapMemory");
    float* f = static_cast<float*>(p);
    for (int i = 0; i < kN; ++i) f[i] = static_cast<float>(i % 251);

    VkDescriptorSetLayoutBinding b[4]{};
    for (uint32_t i = 0; i < 4; ++i)
      b[i] = {i, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
    VkDescriptorSetLayoutCreateInfo sli{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    sli.bindingCount = 4;
    sli.pBindings = b;
    vk_check(vkCreateDescriptorSetLayout(device, &sli, nullptr, &set_layout), "vkCreateDescriptorSetLayout");
    VkPushConstantRange pr{VK_SHADER_STAGE_COMPUTE_BIT, 0, 8};
    VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    pli.setLayoutCount = 1;
    pli.pSetLayouts = &set_layout;
    pli.pushConstantRangeCount = 1;
    pli.pPushConstantRanges = &pr;
    vk_check(vkCreatePipelineLayout(device, &pli, nullptr, &layout), "vkCreatePipelineLayout");
    VkDescriptorPoolSize ps{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 4};
    VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dpi.maxSets = 1;
    dpi.poolSizeCount = 1;
    dpi.pPoolSizes = &ps;
    vk_check(vkCreateDescriptorPool(device, &dpi, nullptr, &pool), "vkCreateDescriptorPool");
    VkDescriptorSetAllocateInfo dai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    dai.descriptorPool = pool;
    dai.descriptorSetCount = 1;
    dai.pSetLayouts = &set_layout;
    vk_check(vkAllocateDescriptorSets(device, &dai, &set), "vkAllocateDescriptorSets");
    VkDescriptorBufferInfo bi[4] = {
        {in, 0, VK_WHOLE_SIZE}, {out, 0, VK_WHOLE_SIZE}, {in, 0, VK_WHOLE_SIZE}, {out, 0, VK_WHOLE_SIZE}};
    VkWriteDescriptorSet w[4]{};
    for (uint32_t i = 0; i < 4; ++i) {
      w[i].sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
      w[i].dstSet = set;
      w[i].dstBinding = i;
      w[i].descriptorCount = 1;
      w[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
      w[i].pBufferInfo = &bi[i];
    }
    vkUpdateDescriptorSets(device, 4, w, 0, nullptr);
    VkCommandPoolCreateInfo cpi{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    cpi.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    cpi.queueFamilyIndex = family;
    vk_check(vkCreateCommandPool(device, &cpi, nullptr, &cmd_pool), "vkCreateCommandPool");
    VkCommandBufferAllocateInfo cai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    cai.commandPool = cmd_pool;
    cai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    cai.commandBufferCount = 1;
    vk_check(vkAllocateCommandBuffers(device, &cai, &cmd), "vkAllocateCommandBuffers");
    VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    vk_check(vkCreateFence(device, &fci, nullptr, &fence), "vkCreateFence");
  }
  ~Vk() {
    vkDeviceWaitIdle(device);
    vkDestroyFence(device, fence, nullptr);
    vkDestroyCommandPool(device, cmd_pool, nullptr);
    vkDestroyDescriptorPool(device, pool, nullptr);
    vkDestroyPipelineLayout(device, layout, nullptr);
    vkDestroyDescriptorSetLayout(device, set_layout, nullptr);
    vkDestroyBuffer(device, in, nullptr);
    vkDestroyBuffer(device, out, nullptr);
    vkFreeMemory(device, in_mem, nullptr);
    vkFreeMemory(device, out_mem, nullptr);
    vkDestroyDevice(device, nullptr);
    vkDestroyInstance(instance, nullptr);
  }

  void make_buffer(VkBuffer& buf, VkDeviceMemory& mem) {
    VkBufferCreateInfo bci{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    bci.size = sizeof(float) * static_cast<VkDeviceSize>(kN);
    bci.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    vk_check(vkCreateBuffer(device, &bci, nullptr, &buf), "vkCreateBuffer");
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(device, buf, &req);
    VkPhysicalDeviceMemoryProperties mp;
    vkGetPhysicalDeviceMemoryProperties(phys, &mp);
    uint32_t type = 0;
    const VkMemoryPropertyFlags want = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    while (type < mp.memoryTypeCount &&
           (!(req.memoryTypeBits & (1u << type)) || (mp.memoryTypes[type].propertyFlags & want) != want))
      ++type;
    VkMemoryAllocateInfo mai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    mai.allocationSize = req.size;
    mai.memoryTypeIndex = type;
    vk_check(vkAllocateMemory(device, &mai, nullptr, &mem), "vkAllocateMemory");
    vk_check(vkBindBufferMemory(device, buf, mem, 0), "vkBindBufferMemory");
  }

  VkPipeline pipeline(const std::vector<uint32_t>& spirv) {
    VkShaderModuleCreateInfo smi{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    smi.codeSize = spirv.size() * 4;
    smi.pCode = spirv.data();
    VkShaderModule module;
    vk_check(vkCreateShaderModule(device, &smi, nullptr, &module), "vkCreateShaderModule");
    VkComputePipelineCreateInfo cpi{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    cpi.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO,
                 nullptr,
                 0,
                 VK_SHADER_STAGE_COMPUTE_BIT,
                 module,
                 "main",
                 nullptr};
    cpi.layout = layout;
    VkPipeline p;
    vk_check(vkCreateComputePipelines(device, VK_NULL_HANDLE, 1, &cpi, nullptr, &p), "vkCreateComputePipelines");
    vkDestroyShaderModule(device, module, nullptr);
    return p;
  }

  double run(VkPipeline p, uint32_t groups) {
    VkCommandBufferBeginInfo cbi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    vk_check(vkBeginCommandBuffer(cmd, &cbi), "vkBeginCommandBuffer");
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, p);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, layout, 0, 1, &set, 0, nullptr);
    const int pcs[2] = {kW, kH};
    vkCmdPushConstants(cmd, layout, VK_SHADER_STAGE_COMPUTE_BIT, 0, 8, pcs);
    vkCmdDispatch(cmd, groups, 1, 1);
    vk_check(vkEndCommandBuffer(cmd), "vkEndCommandBuffer");
    VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    si.commandBufferCount = 1;
    si.pCommandBuffers = &cmd;
    const auto t0 = std::chrono::steady_clock::now();
    vk_check(vkQueueSubmit(queue, 1, &si, fence), "vkQueueSubmit");
    vk_check(vkWaitForFences(device, 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    vkResetFences(device, 1, &fence);
    vkResetCommandBuffer(cmd, 0);
    return ms;
  }
};

std::vector<uint32_t> compile_glsl(const std::string& src, int index) {
  const std::string base = "/tmp/daa_vk_access_" + std::to_string(index);
  std::ofstream(base + ".comp") << src;
  const std::string cmd =
      std::string(DAA_GLSLANG) + " -V --target-env vulkan1.1 --quiet -o " + base + ".spv " + base + ".comp";
  if (std::system(cmd.c_str()) != 0) throw std::runtime_error("glslangValidator failed on " + base + ".comp");
  std::ifstream f(base + ".spv", std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::vector<uint32_t> words(bytes.size() / 4);
  std::memcpy(words.data(), bytes.data(), words.size() * 4);
  return words;
}

void print(const char* api, const char* name, const char* what, double ms, double bytes) {
  std::printf("%-8s %-30s %-7s %9.1f ms %7.2f GB/s  %6.2f ns/px\n", api, name, what, ms, bytes / ms / 1e6,
              ms * 1e6 / kN);
}

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::max(1, std::atoi(argv[1])) : 5;
  const double bytes = 2.0 * sizeof(float) * kN;  // one read and one write per pixel (nominal)
  std::printf("%d x %d float, median of %d; GB/s counts one read + one write per pixel; LP_NATIVE_VECTOR_WIDTH=%s\n",
              kW, kH, reps, std::getenv("LP_NATIVE_VECTOR_WIDTH") ? std::getenv("LP_NATIVE_VECTOR_WIDTH") : "(unset)");
  try {
    Vk vk;
    std::printf("Vulkan device: %s\n", vk.name.c_str());
    int index = 0;
    for (const Variant& v : kVariants) {
      VkPipeline p = vk.pipeline(compile_glsl(std::string(kGlslHead) + v.glsl + "\n}\n", index++));
      const uint32_t groups = static_cast<uint32_t>(kN / v.per_invocation / 64);
      vk.run(p, groups);  // warm-up
      std::vector<double> t;
      for (int r = 0; r < reps; ++r) t.push_back(vk.run(p, groups));
      print("vulkan", v.name, v.what, median(t), bytes);
      vkDestroyPipeline(vk.device, p, nullptr);
    }
  } catch (const std::exception& e) {
    std::printf("vulkan: %s\n", e.what());
  }
  try {
    cl_platform_id platform;
    cl_check(clGetPlatformIDs(1, &platform, nullptr), "clGetPlatformIDs");
    cl_device_id device;
    cl_check(clGetDeviceIDs(platform, CL_DEVICE_TYPE_ALL, 1, &device, nullptr), "clGetDeviceIDs");
    char dname[256] = {};
    clGetDeviceInfo(device, CL_DEVICE_NAME, sizeof dname, dname, nullptr);
    std::printf("OpenCL device: %s\n", dname);
    cl_int err;
    cl_context ctx = clCreateContext(nullptr, 1, &device, nullptr, nullptr, &err);
    cl_check(err, "clCreateContext");
    cl_command_queue q = clCreateCommandQueue(ctx, device, 0, &err);
    cl_check(err, "clCreateCommandQueue");
    std::vector<float> host(kN);
    for (int i = 0; i < kN; ++i) host[i] = static_cast<float>(i % 251);
    cl_mem in =
        clCreateBuffer(ctx, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, 4 * static_cast<size_t>(kN), host.data(), &err);
    cl_check(err, "clCreateBuffer");
    cl_mem out = clCreateBuffer(ctx, CL_MEM_WRITE_ONLY, 4 * static_cast<size_t>(kN), nullptr, &err);
    cl_check(err, "clCreateBuffer");
    const char* src = kOpenCl;
    cl_program prog = clCreateProgramWithSource(ctx, 1, &src, nullptr, &err);
    cl_check(err, "clCreateProgramWithSource");
    cl_check(clBuildProgram(prog, 1, &device, "", nullptr, nullptr), "clBuildProgram");
    struct ClVariant {
      const char* kernel;
      const char* name;
      const char* what;
      int dims;
      size_t global[2];
    };
    const ClVariant cvs[] = {{"copy1", "copy, 1 px/item, scalar", "2", 1, {size_t(kN), 1}},
                             {"copy4", "copy, 4 px/item, float4", "0.5", 1, {size_t(kN / 4), 1}},
                             {"stencil1", "stencil, 1 px/item, scalar", "6", 2, {size_t(kW), size_t(kH)}}};
    for (const ClVariant& cv : cvs) {
      cl_kernel k = clCreateKernel(prog, cv.kernel, &err);
      cl_check(err, "clCreateKernel");
      clSetKernelArg(k, 0, sizeof in, &in);
      clSetKernelArg(k, 1, sizeof out, &out);
      if (cv.dims == 2) {
        clSetKernelArg(k, 2, sizeof(int), &kW);
        clSetKernelArg(k, 3, sizeof(int), &kH);
      }
      auto once = [&] {
        const auto t0 = std::chrono::steady_clock::now();
        cl_check(clEnqueueNDRangeKernel(q, k, static_cast<cl_uint>(cv.dims), nullptr, cv.global, nullptr, 0, nullptr,
                                        nullptr),
                 "clEnqueueNDRangeKernel");
        cl_check(clFinish(q), "clFinish");
        return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      };
      once();
      std::vector<double> t;
      for (int r = 0; r < reps; ++r) t.push_back(once());
      print("opencl", cv.name, cv.what, median(t), bytes);
      clReleaseKernel(k);
    }
    clReleaseProgram(prog);
    clReleaseMemObject(in);
    clReleaseMemObject(out);
    clReleaseCommandQueue(q);
    clReleaseContext(ctx);
  } catch (const std::exception& e) {
    std::printf("opencl: %s\n", e.what());
  }
  return 0;
}
