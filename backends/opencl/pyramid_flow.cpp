// backends/opencl/pyramid_flow.cpp - K5's device primitives on OpenCL: one launch per
// step of kernels/pyramid_flow/pyramid_flow.cl, and K4's own sweep kernels
// (kernels/horn_schunck/horn_schunck.cl, plain path) on the warp's Ix, Iy, It.
// Images here are single buffers: the host bands larger ones (host/src/bands_pyramid.cpp).
#include "backends/opencl/pyramid_flow.h"

#include <algorithm>

namespace daa::opencl {
namespace {

const std::string kFloat = "-DPIXEL=float -DPIXEL_IS_FLOAT=1";

}  // namespace

void PyramidLauncher::launch2(cl_kernel k, int w, int h, const char* what) {
  std::size_t lx = 1;
  const std::size_t cap = std::min<std::size_t>({rt_.kernel_work_group(k), rt_.device().max_item[0], 64});
  while (lx * 2 <= cap && lx < static_cast<std::size_t>(w)) lx *= 2;
  const std::size_t g[2] = {static_cast<std::size_t>(w), static_cast<std::size_t>(h)}, l[2] = {lx, 1};
  rt_.launch(k, 2, g, l, what);
}

std::pair<double, double> PyramidLauncher::range(const ClBuffer& i1, const ClBuffer& i2) {
  cl_kernel k = rt_.kernel(kPyramidFlowSource, frame_options(i1.type), "pf_range");
  std::size_t ls = 1;
  while (ls * 2 <= std::min<std::size_t>({rt_.kernel_work_group(k), rt_.device().max_item[0], 256})) ls *= 2;
  const std::size_t groups = 64;
  if (!scratch_.partials.get()) scratch_.partials = DeviceMemory(rt_.context(), groups * 2 * sizeof(float), memory_);
  const cl_int n = static_cast<cl_int>(static_cast<std::size_t>(i1.width) * i1.height);
  Runtime::set_args(k, i1.mem, i2.mem, n, scratch_.partials, LocalBytes{ls * sizeof(float)},
                    LocalBytes{ls * sizeof(float)});
  const std::size_t g[1] = {groups * ls}, l[1] = {ls};
  rt_.launch(k, 1, g, l, "pf_range");
  std::vector<float> part(groups * 2);
  check(clEnqueueReadBuffer(rt_.queue(), scratch_.partials.get(), CL_TRUE, 0, part.size() * sizeof(float), part.data(),
                            0, nullptr, nullptr),
        "clEnqueueReadBuffer(pf_range)");
  float mn = part[0], mx = part[1];
  for (std::size_t i = 0; i < groups; ++i) mn = std::min(mn, part[2 * i]), mx = std::max(mx, part[2 * i + 1]);
  // f(I) in double, as the host defines it (raw u8/u16 values are exact in float).
  const double scale = i1.type == PixelType::u8 ? 255.0 : i1.type == PixelType::u16 ? 65535.0 : 1.0;
  return {mn / scale, mx / scale};
}

void PyramidLauncher::normalise(const ClBuffer& in, ClBuffer& out, double lo, double hi) {
  cl_kernel k = rt_.kernel(kPyramidFlowSource, frame_options(in.type), "pf_normalise");
  const cl_int n = static_cast<cl_int>(static_cast<std::size_t>(in.width) * in.height);
  Runtime::set_args(k, in.mem, out.mem, n, static_cast<float>(lo), static_cast<float>(hi - lo));
  const std::size_t g[1] = {static_cast<std::size_t>(n)}, l[1] = {64};
  rt_.launch(k, 1, g, l, "pf_normalise");
}

const DeviceMemory& PyramidLauncher::weights_for(std::span<const double> weights) {
  const std::vector<double> key(weights.begin(), weights.end());
  for (std::size_t i = 0; i < scratch_.weight_keys.size(); ++i)
    if (scratch_.weight_keys[i] == key) return scratch_.weights[i];
  std::vector<float> f(weights.begin(), weights.end());
  DeviceMemory m(rt_.context(), f.size() * sizeof(float), memory_, CL_MEM_READ_ONLY);
  check(clEnqueueWriteBuffer(rt_.queue(), m.get(), CL_TRUE, 0, f.size() * sizeof(float), f.data(), 0, nullptr, nullptr),
        "clEnqueueWriteBuffer(blur weights)");
  // A plan uses two sigmas; keep a handful so alternating plans do not re-upload forever.
  if (scratch_.weights.size() >= 8) {
    scratch_.weight_keys.erase(scratch_.weight_keys.begin());
    scratch_.weights.erase(scratch_.weights.begin());
  }
  scratch_.weight_keys.push_back(key);
  scratch_.weights.push_back(std::move(m));
  return scratch_.weights.back();
}

void PyramidLauncher::blur(const ClBuffer& in, ClBuffer& tmp, ClBuffer& out, std::span<const double> weights) {
  const DeviceMemory& g = weights_for(weights);
  const cl_int r = static_cast<cl_int>(weights.size() / 2), w = in.width, h = in.height;
  cl_kernel rows = rt_.kernel(kPyramidFlowSource, kFloat, "pf_blur_rows");
  Runtime::set_args(rows, in.mem, tmp.mem, w, h, g, r);
  launch2(rows, w, h, "pf_blur_rows");
  cl_kernel cols = rt_.kernel(kPyramidFlowSource, kFloat, "pf_blur_cols");
  Runtime::set_args(cols, tmp.mem, out.mem, w, h, g, r);
  launch2(cols, w, h, "pf_blur_cols");
}

void PyramidLauncher::reduce(const ClBuffer& in, ClBuffer& out) {
  cl_kernel k = rt_.kernel(kPyramidFlowSource, kFloat, "pf_reduce");
  Runtime::set_args(k, in.mem, out.mem, in.width, in.height, out.width, out.height);
  launch2(k, out.width, out.height, "pf_reduce");
}

void PyramidLauncher::prolong(const ClBuffer& coarse, ClBuffer& fine) {
  cl_kernel k = rt_.kernel(kPyramidFlowSource, kFloat, "pf_prolong");
  Runtime::set_args(k, coarse.mem, coarse.width, coarse.height, fine.mem, fine.width, fine.height);
  launch2(k, fine.width, fine.height, "pf_prolong");
}

void PyramidLauncher::gradient(const ClBuffer& b, ClBuffer& bx, ClBuffer& by) {
  cl_kernel k = rt_.kernel(kPyramidFlowSource, kFloat, "pf_gradient");
  Runtime::set_args(k, b.mem, bx.mem, by.mem, b.width, b.height);
  launch2(k, b.width, b.height, "pf_gradient");
}

void PyramidLauncher::warp(const ClBuffer& a, const ClBuffer& b, const ClBuffer& bx, const ClBuffer& by,
                           const ClBuffer& u, const ClBuffer& v, ClBuffer& ix, ClBuffer& iy, ClBuffer& it) {
  cl_kernel k = rt_.kernel(kPyramidFlowSource, kFloat, "pf_warp");
  Runtime::set_args(k, a.mem, b.mem, bx.mem, by.mem, u.mem, v.mem, ix.mem, iy.mem, it.mem, a.width, a.height);
  launch2(k, a.width, a.height, "pf_warp");
}

void PyramidLauncher::sweeps(const ClBuffer& ix, const ClBuffer& iy, const ClBuffer& it, ClBuffer& u, ClBuffer& v,
                             ClBuffer* next_u, ClBuffer* next_v, const FlowParams& p) {
  const cl_int w = u.width, h = u.height;
  const float alpha2 = static_cast<float>(p.alpha * p.alpha);
  const std::string options = kFloat + (p.variant == FlowVariant::sor ? " -DSOR=1" : "");
  if (p.variant == FlowVariant::jacobi) {
    // K4's hs_jacobi, ping-ponging with the plan's second pair.
    cl_kernel k = rt_.kernel(kHornSchunckSource, options, "hs_jacobi");
    for (int i = 0; i < p.iterations; ++i) {
      const bool even = i % 2 == 0;
      ClBuffer& su = even ? u : *next_u;
      ClBuffer& sv = even ? v : *next_v;
      ClBuffer& du = even ? *next_u : u;
      ClBuffer& dv = even ? *next_v : v;
      Runtime::set_args(k, su.mem, sv.mem, du.mem, dv.mem, ix.mem, iy.mem, it.mem, w, h, alpha2);
      launch2(k, w, h, "hs_jacobi");
    }
    if (p.iterations % 2 == 1) {
      const std::size_t bytes = static_cast<std::size_t>(w) * h * sizeof(float);
      check(clEnqueueCopyBuffer(rt_.queue(), next_u->mem.get(), u.mem.get(), 0, 0, bytes, 0, nullptr, nullptr),
            "clEnqueueCopyBuffer");
      check(clEnqueueCopyBuffer(rt_.queue(), next_v->mem.get(), v.mem.get(), 0, 0, bytes, 0, nullptr, nullptr),
            "clEnqueueCopyBuffer");
    }
    rt_.finish();
    return;
  }
  // K4's hs_colour, one launch per colour.
  const float omega = p.variant == FlowVariant::sor ? static_cast<float>(p.omega) : 1.0f;
  cl_kernel k = rt_.kernel(kHornSchunckSource, options, "hs_colour");
  for (int i = 0; i < p.iterations; ++i)
    for (cl_int c = 0; c < 4; ++c) {
      Runtime::set_args(k, u.mem, v.mem, ix.mem, iy.mem, it.mem, w, h, alpha2, omega, c);
      launch2(k, (w + 1) / 2, (h + 1) / 2, "hs_colour");
    }
  // Complete each warp's sweeps, as K4's launcher completes its call: the flow is done when
  // horn_schunck_pyramid returns (a timing of the call then measures the work, not the enqueue).
  rt_.finish();
}

void PyramidLauncher::magnitude(const ClBuffer& u, const ClBuffer& v, ClBuffer* magnitude, ClBuffer* mask, double tau) {
  cl_kernel k = rt_.kernel(kHornSchunckSource, kFloat, "hs_magnitude");
  const cl_mem mag = magnitude ? magnitude->mem.get() : nullptr;
  const cl_mem msk = mask ? mask->mem.get() : nullptr;
  const cl_int want_mag = magnitude ? 1 : 0, want_mask = mask ? 1 : 0,
               count = static_cast<cl_int>(static_cast<std::size_t>(u.width) * u.height);
  Runtime::set_args(k, u.mem, v.mem, mag, msk, want_mag, want_mask, static_cast<float>(tau), count);
  const std::size_t g[1] = {static_cast<std::size_t>(count)}, l[1] = {64};
  rt_.launch(k, 1, g, l, "hs_magnitude");
  rt_.finish();
}

}  // namespace daa::opencl
