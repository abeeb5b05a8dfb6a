// backends/opencl/fit_launcher.cpp - K3 launcher: kernels/fit/fit.cl.
#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "backends/opencl/launchers.h"

namespace daa::opencl {
namespace {
constexpr int kOutStride = 24;  // 19 descriptor values, sse, u0, v0, kx, ky (fit.cl)

std::string frame_options(PixelType t) {
  switch (t) {
    case PixelType::u8: return "-DPIXEL=uchar -DPIXEL_MAX=255.0f";
    case PixelType::u16: return "-DPIXEL=ushort -DPIXEL_MAX=65535.0f";
    case PixelType::f32: return "-DPIXEL=float -DPIXEL_IS_FLOAT=1";
  }
  return "";
}
// ---- float64 Levenberg-Marquardt for refine > 0 (see launch_fit): the same choices as the
// reference (backends/reference/fit.cpp): Marquardt damping with diag floored at 1e-12 of its
// largest entry, one trial per step, accept iff the residual SSE strictly drops, lambda in
// [1e-20, 1e20], sigma clamped after each trial.
struct Model {
  double sx, sy, bc, s;
};
double tmpl(double x, double y, double sx, double sy) {
  return std::exp(-x * x / (2 * sx * sx) - y * y / (2 * sy * sy)) / (2 * std::numbers::pi * sx * sy);
}
double sse_of(const std::vector<double>& vc, int r, int u0, int v0, const Model& m) {
  const int n = 2 * r + 1;
  double sse = 0;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u) {
      const double d = m.bc + m.s * tmpl(u - u0, v - v0, m.sx, m.sy) - vc[(v + r) * n + (u + r)];
      sse += d * d;
    }
  return sse;
}

void refine_fit(Fit& f, const std::vector<double>& V, const FitParams& p, const std::vector<double>& sigmas) {
  const int r = p.r, n = 2 * r + 1, u0 = f.u0, v0 = f.v0;
  double mu = 0;
  for (double x : V) mu += x;
  mu /= static_cast<double>(n) * n;
  std::vector<double> vc(V.size());
  for (std::size_t k = 0; k < V.size(); ++k) vc[k] = V[k] - mu;
  // The device's grid cell, its closed-form (b, s) again in float64.
  Model cur{sigmas[f.sigma_x_index], sigmas[f.sigma_y_index], 0, 0};
  double st = 0, stt = 0, stv = 0;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u) {
      const double t = tmpl(u - u0, v - v0, cur.sx, cur.sy);
      st += t;
      stt += t * t;
      stv += t * vc[(v + r) * n + (u + r)];
    }
  const double cnt = static_cast<double>(n) * n, det = cnt * stt - st * st;
  if (det > 0) {
    cur.s = cnt * stv / det;
    cur.bc = -cur.s * st / cnt;
  }
  double cur_sse = sse_of(vc, r, u0, v0, cur);
  const double lo = p.sigma_min / 2, hi = 2 * (p.sigma_min + (p.sigma_count - 1) * p.sigma_step);
  double lambda = 1e-3;
  for (int it = 0; it < p.refine; ++it) {
    Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
    Eigen::Vector4d jtr = Eigen::Vector4d::Zero();
    for (int v = -r; v <= r; ++v)
      for (int u = -r; u <= r; ++u) {
        const double x = u - u0, y = v - v0, t = tmpl(x, y, cur.sx, cur.sy);
        const Eigen::Vector4d j(cur.s * t * (x * x / (cur.sx * cur.sx * cur.sx) - 1 / cur.sx),
                                cur.s * t * (y * y / (cur.sy * cur.sy * cur.sy) - 1 / cur.sy), 1.0, t);
        jtj += j * j.transpose();
        jtr += j * (cur.bc + cur.s * t - vc[(v + r) * n + (u + r)]);
      }
    Eigen::Vector4d diag = jtj.diagonal();
    const double floor = 1e-12 * diag.maxCoeff();
    for (int i = 0; i < 4; ++i) diag[i] = std::max(diag[i], floor);
    const Eigen::Vector4d delta =
        (jtj + lambda * Eigen::Matrix4d(diag.asDiagonal())).colPivHouseholderQr().solve(-jtr);
    const Model trial{std::clamp(cur.sx + delta[0], lo, hi), std::clamp(cur.sy + delta[1], lo, hi),
                      cur.bc + delta[2], cur.s + delta[3]};
    const double trial_sse = sse_of(vc, r, u0, v0, trial);
    if (std::isfinite(trial_sse) && trial_sse < cur_sse) {
      cur = trial;
      cur_sse = trial_sse;
      lambda = std::max(lambda / 10, 1e-20);
    } else {
      lambda = std::min(lambda * 10, 1e20);
    }
  }
  // Descriptor of the refined model (SPEC K3).
  constexpr double eps = 1e-6;
  std::array<double, 5> pos{}, neg{};  // UL, UR, LL, LR, C
  const int half = r / 2;
  for (int v = -r; v <= r; ++v)
    for (int u = -r; u <= r; ++u) {
      const double d = cur.bc + cur.s * tmpl(u - u0, v - v0, cur.sx, cur.sy) - vc[(v + r) * n + (u + r)];
      const bool in[5] = {u < 0 && v < 0, u > 0 && v < 0, u < 0 && v > 0, u > 0 && v > 0,
                          std::abs(u) <= half && std::abs(v) <= half};
      for (int k = 0; k < 5; ++k)
        if (in[k]) (d > 0 ? pos[k] : neg[k]) += std::abs(d);
    }
  const double b = cur.bc + mu, bden = std::max(std::abs(b), eps);
  auto slog = [&](double y) { return std::log(std::max(y, eps) / bden); };
  f.descriptor = {b, cur.s, cur.sx, cur.sy, (bden + std::abs(cur.s) / (2 * std::numbers::pi * cur.sx * cur.sy)) / bden,
                  slog(*std::min_element(pos.begin(), pos.end())), slog(*std::max_element(pos.begin(), pos.end())),
                  slog(*std::min_element(neg.begin(), neg.end())), slog(*std::max_element(neg.begin(), neg.end())),
                  slog(pos[0]), slog(pos[1]), slog(pos[2]), slog(pos[3]), slog(pos[4]),
                  slog(neg[0]), slog(neg[1]), slog(neg[2]), slog(neg[3]), slog(neg[4])};
  f.sse = cur_sse;
}

}  // namespace

std::shared_ptr<const void> make_fit_plan(Runtime& rt, std::shared_ptr<const detail::FitTemplates> t,
                                          detail::MemoryCounter& memory) {
  auto plan = std::make_shared<ClFitPlan>();
  const std::vector<float> g(t->g.begin(), t->g.end()), sig(t->sigmas.begin(), t->sigmas.end());
  plan->g = DeviceMemory(rt.context(), g.size() * sizeof(float), memory);
  plan->sigmas = DeviceMemory(rt.context(), sig.size() * sizeof(float), memory);
  check(clEnqueueWriteBuffer(rt.queue(), plan->g.get(), CL_TRUE, 0, g.size() * sizeof(float), g.data(), 0, nullptr,
                             nullptr),
        "clEnqueueWriteBuffer(templates)");
  check(clEnqueueWriteBuffer(rt.queue(), plan->sigmas.get(), CL_TRUE, 0, sig.size() * sizeof(float), sig.data(), 0,
                             nullptr, nullptr),
        "clEnqueueWriteBuffer(sigmas)");
  plan->templates = std::move(t);
  return plan;
}

std::vector<Fit> launch_fit(Runtime& rt, const ClBuffer& frame, std::span<const Point> at, const ClFitPlan& plan,
                            detail::MemoryCounter& memory) {
  if (at.empty()) return {};
  const FitParams& p = plan.templates->params;
  const cl_int count = static_cast<cl_int>(at.size());
  std::vector<cl_int> pts(2 * at.size());
  for (std::size_t i = 0; i < at.size(); ++i) {
    pts[2 * i] = at[i].x;
    pts[2 * i + 1] = at[i].y;
  }
  DeviceMemory dpts(rt.context(), pts.size() * sizeof(cl_int), memory);
  DeviceMemory dout(rt.context(), at.size() * kOutStride * sizeof(float), memory);
  check(clEnqueueWriteBuffer(rt.queue(), dpts.get(), CL_FALSE, 0, pts.size() * sizeof(cl_int), pts.data(), 0, nullptr,
                             nullptr),
        "clEnqueueWriteBuffer(points)");
  const std::string options = frame_options(frame.type) + " -DR=" + std::to_string(p.r) +
                              " -DK=" + std::to_string(p.sigma_count);
  cl_kernel k = rt.kernel(kFitSource, options, "fit");
  // Refinement (m > 0) runs on the host in float64 from the device's grid cell and window:
  // near the optimum the SSE differences LM must resolve (1e-4 relative of SSEs down to 1e-9)
  // are below float32's rounding of the residuals (exp() alone is off by ~1e-7 relative), so a
  // float32 LM stalls above the reference's SSE. refine = -1 asks the kernel for the windows.
  const bool host_refine = p.refine > 0;
  const std::size_t nn = static_cast<std::size_t>(2 * p.r + 1) * (2 * p.r + 1);
  DeviceMemory dwin;
  if (host_refine) dwin = DeviceMemory(rt.context(), at.size() * nn * sizeof(float), memory);
  const cl_int w = frame.width, h = frame.height, refine = host_refine ? -1 : 0;
  const cl_mem win = host_refine ? dwin.get() : nullptr;
  Runtime::set_args(k, frame.mem, w, h, dpts, count, plan.g, plan.sigmas, refine, dout, win);
  // Small groups: candidate lists are short and each work-item carries a whole window.
  const std::size_t lx = std::min<std::size_t>({rt.kernel_work_group(k), rt.device().max_item[0], 16});
  const std::size_t g1[1] = {at.size()}, l1[1] = {lx};
  rt.launch(k, 1, g1, l1, "fit");
  std::vector<float> res(at.size() * kOutStride);
  check(clEnqueueReadBuffer(rt.queue(), dout.get(), CL_TRUE, 0, res.size() * sizeof(float), res.data(), 0, nullptr,
                            nullptr),
        "clEnqueueReadBuffer(fits)");
  std::vector<Fit> out(at.size());
  for (std::size_t i = 0; i < at.size(); ++i) {
    const float* o = res.data() + i * kOutStride;
    Fit& f = out[i];
    f.x = at[i].x;
    f.y = at[i].y;
    for (int d = 0; d < kDescriptorSize; ++d) f.descriptor[d] = o[d];
    f.sse = o[19];
    f.u0 = static_cast<int>(o[20]);
    f.v0 = static_cast<int>(o[21]);
    f.sigma_x_index = static_cast<int>(o[22]);
    f.sigma_y_index = static_cast<int>(o[23]);
  }
  if (host_refine) {
    std::vector<float> raw(at.size() * nn);
    check(clEnqueueReadBuffer(rt.queue(), dwin.get(), CL_TRUE, 0, raw.size() * sizeof(float), raw.data(), 0, nullptr,
                              nullptr),
          "clEnqueueReadBuffer(windows)");
    const double scale = frame.type == PixelType::u8 ? 255.0 : frame.type == PixelType::u16 ? 65535.0 : 1.0;
    std::vector<double> V(nn);
    for (std::size_t i = 0; i < at.size(); ++i) {
      for (std::size_t k2 = 0; k2 < nn; ++k2) V[k2] = raw[i * nn + k2] / scale;
      refine_fit(out[i], V, p, plan.templates->sigmas);
    }
  }
  return out;
}

}  // namespace daa::opencl
