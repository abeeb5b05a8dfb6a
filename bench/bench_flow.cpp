// bench/bench_flow.cpp - K4 on every backend (each variant, each iteration count) and its
// peers: a plain single-threaded Jacobi loop over precomputed derivatives, and the pip
// package pyoptflow run as a python subprocess on the same frames.
// Floor per iteration: read u, v and three coefficients (Ix, Iy, It), write u, v: 28 bytes a
// pixel, plus reading both frames once.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "bench_common.h"

#ifndef DAA_BENCH_SOURCE_DIR
#define DAA_BENCH_SOURCE_DIR "."
#endif

namespace daa::bench {

namespace {

std::vector<float> to_f(const HostImage& im) {
  std::vector<float> f(std::size_t(im.width()) * im.height());
  const double scale = pixel_scale(im.type());
  for (int y = 0; y < im.height(); ++y)
    for (int x = 0; x < im.width(); ++x) {
      const std::size_t i = std::size_t(y) * im.width() + x;
      switch (im.type()) {
        case PixelType::u8:
          f[i] = static_cast<float>(im.at<std::uint8_t>(x, y) / scale);
          break;
        case PixelType::u16:
          f[i] = static_cast<float>(im.at<std::uint16_t>(x, y) / scale);
          break;
        case PixelType::f32:
          f[i] = im.at<float>(x, y);
          break;
      }
    }
  return f;
}

// The plain loop: derivatives once (SPEC's 2x2x2 cube, replicate), then one Jacobi pass per
// iteration; single thread, float.
void plain_jacobi(const std::vector<float>& e1, const std::vector<float>& e2, int W, int H, double alpha, int iters,
                  std::vector<float>& u, std::vector<float>& v) {
  const std::size_t n = std::size_t(W) * H;
  std::vector<float> ix(n), iy(n), it(n), inv(n);
  auto at = [&](const std::vector<float>& e, int x, int y) {
    return e[std::size_t(std::min(y, H - 1)) * W + std::min(x, W - 1)];
  };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const std::size_t i = std::size_t(y) * W + x;
      const float a00 = at(e1, x, y), a10 = at(e1, x + 1, y), a01 = at(e1, x, y + 1), a11 = at(e1, x + 1, y + 1);
      const float b00 = at(e2, x, y), b10 = at(e2, x + 1, y), b01 = at(e2, x, y + 1), b11 = at(e2, x + 1, y + 1);
      ix[i] = 0.25f * ((a10 - a00) + (a11 - a01) + (b10 - b00) + (b11 - b01));
      iy[i] = 0.25f * ((a01 - a00) + (a11 - a10) + (b01 - b00) + (b11 - b10));
      it[i] = 0.25f * ((b00 - a00) + (b10 - a10) + (b01 - a01) + (b11 - a11));
      inv[i] = 1.0f / static_cast<float>(alpha * alpha + double(ix[i]) * ix[i] + double(iy[i]) * iy[i]);
    }
  u.assign(n, 0.0f);
  v.assign(n, 0.0f);
  std::vector<float> nu(n), nv(n);
  for (int k = 0; k < iters; ++k) {
    for (int y = 0; y < H; ++y) {
      const std::size_t ym = std::size_t(std::max(y - 1, 0)) * W, y0 = std::size_t(y) * W,
                        yp = std::size_t(std::min(y + 1, H - 1)) * W;
      for (int x = 0; x < W; ++x) {
        const int xm = std::max(x - 1, 0), xp = std::min(x + 1, W - 1);
        const float ub = (u[y0 + xm] + u[y0 + xp] + u[ym + x] + u[yp + x]) * (1.0f / 6) +
                         (u[ym + xm] + u[ym + xp] + u[yp + xm] + u[yp + xp]) * (1.0f / 12);
        const float vb = (v[y0 + xm] + v[y0 + xp] + v[ym + x] + v[yp + x]) * (1.0f / 6) +
                         (v[ym + xm] + v[ym + xp] + v[yp + xm] + v[yp + xp]) * (1.0f / 12);
        const std::size_t i = y0 + x;
        const float t = (ix[i] * ub + iy[i] * vb + it[i]) * inv[i];
        nu[i] = ub - ix[i] * t;
        nv[i] = vb - iy[i] * t;
      }
    }
    u.swap(nu);
    v.swap(nv);
  }
}

// Difference of two flows over the interior (a margin where border handling can reach),
// `shift` pixels of b's index ahead of a's (pyoptflow's derivatives sit one pixel up-left).
json flow_diff(const std::vector<float>& au, const std::vector<float>& av, const std::vector<float>& bu,
               const std::vector<float>& bv, int W, int H, int margin, int shift) {
  double maxd = 0, sum2 = 0, ref2 = 0;
  std::size_t n = 0;
  for (int y = margin; y < H - margin - shift; ++y)
    for (int x = margin; x < W - margin - shift; ++x) {
      const std::size_t i = std::size_t(y) * W + x, j = std::size_t(y + shift) * W + x + shift;
      const double du = double(au[i]) - bu[j], dv = double(av[i]) - bv[j];
      maxd = std::max({maxd, std::fabs(du), std::fabs(dv)});
      sum2 += du * du + dv * dv;
      ref2 += double(au[i]) * au[i] + double(av[i]) * av[i];
      ++n;
    }
  if (n == 0) return {{"pixels", 0}, {"margin", margin}, {"shift", shift}};
  return {{"pixels", n},
          {"margin", margin},
          {"shift", shift},
          {"max_abs", maxd},
          {"rms", std::sqrt(sum2 / double(n))},
          {"relative_l2", ref2 > 0 ? std::sqrt(sum2 / ref2) : 0.0},
          {"flow_rms", std::sqrt(ref2 / double(n))}};
}

void write_npy(const std::string& path, const std::vector<float>& f, int W, int H) {
  std::string header =
      "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(H) + ", " + std::to_string(W) + "), }";
  while ((10 + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x01\x00", 8);
  const std::uint16_t len = static_cast<std::uint16_t>(header.size());
  out.put(char(len & 0xff));
  out.put(char(len >> 8));
  out << header;
  out.write(reinterpret_cast<const char*>(f.data()), std::streamsize(f.size() * sizeof(float)));
  if (!out) throw Error(ErrorCategory::io, "writing " + path + " failed");
}

std::vector<float> read_npy(const std::string& path, std::size_t count) {
  std::ifstream in(path, std::ios::binary);
  char magic[8];
  in.read(magic, 8);
  unsigned char l[2];
  in.read(reinterpret_cast<char*>(l), 2);
  const std::size_t header_len = std::size_t(l[0]) | (std::size_t(l[1]) << 8);
  std::string header(header_len, ' ');
  in.read(header.data(), std::streamsize(header.size()));
  if (!in || header.find("'<f4'") == std::string::npos || header.find("False") == std::string::npos)
    throw Error(ErrorCategory::io, path + " is not a C-order float32 .npy file");
  std::vector<float> f(count);
  in.read(reinterpret_cast<char*>(f.data()), std::streamsize(count * sizeof(float)));
  if (!in) throw Error(ErrorCategory::io, path + " holds fewer than " + std::to_string(count) + " values");
  return f;
}

std::string run_capture(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) throw Error(ErrorCategory::io, "cannot run: " + cmd);
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int rc = pclose(p);
  if (rc != 0) throw Error(ErrorCategory::io, "'" + cmd + "' failed (status " + std::to_string(rc) + "): " + out);
  return out;
}

}  // namespace

void bench_flow(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                const Frames& frames) {
  const Options& opt = run.options();
  const int W = size.width, H = size.height;
  const double px = double(W) * H;
  const std::string truth = truth_backend(ctxs);
  const std::vector<float> e1 = to_f(frames.frame), e2 = to_f(frames.next);

  for (int iters : opt.iterations) {
    const FlowParams base{};
    std::vector<float> ref_u, ref_v;  // the truth backend's jacobi flow (peer comparisons)
    std::string jacobi_key;
    for (FlowVariant variant : opt.variants) {
      FlowParams fp = base;
      fp.iterations = iters;
      fp.variant = variant;
      json params{{"alpha", fp.alpha}, {"iterations", iters}, {"variant", to_string(variant)}};
      if (variant == FlowVariant::sor) params["omega"] = fp.omega;
      for (const auto& name : ordered_backends(ctxs)) {
        auto& oc = ctxs.at(name);
        Record r = make_record("flow", name, size, type, params);
        r.work = px * iters / 1e6;
        r.work_unit = "Mpixel-iteration";
        r.floor_bytes = px * (2.0 * double(pixel_size(type)) + 28.0 * iters);
        if (variant == FlowVariant::jacobi) jacobi_key = compare_key(r);
        const std::string what = "flow " + name + " " + to_string(variant) + " N=" + std::to_string(iters) + " " +
                                 to_string(type) + " " + size.label;
        measure_backend(run, oc, r, what, [&](Context& ctx, Record& r) {
          MemoryProbe probe(&ctx);
          Image i1 = ctx.create_image(type, W, H), i2 = ctx.create_image(type, W, H);
          HostImage hu(PixelType::f32, W, H), hv(PixelType::f32, W, H);
          const Timing t = measure(opt, [&] {
            return timed_flow(ctx, frames, i1, i2, hu, hv,
                              [&](Image& a, Image& b) { return ctx.horn_schunck(a, b, fp); });
          });
          r.timing = t;
          r.first_run = first_run_json(oc, std::nullopt, t.first_call_ms);
          r.memory = probe.finish(bytes_of(hu) + bytes_of(hv));
          if (variant == FlowVariant::jacobi && name == truth) {
            ref_u.assign(hu.row<float>(0), hu.row<float>(0) + std::size_t(W) * H);
            ref_v.assign(hv.row<float>(0), hv.row<float>(0) + std::size_t(W) * H);
          }
        });
      }
    }
    if (jacobi_key.empty()) {  // no jacobi measured: compare the peers with the first variant
      Record probe_rec =
          make_record("flow", "", size, type,
                      json{{"alpha", base.alpha}, {"iterations", iters}, {"variant", to_string(opt.variants.front())}});
      jacobi_key = compare_key(probe_rec);
    }

    const json peer_params{{"alpha", base.alpha}, {"iterations", iters}, {"variant", "jacobi"}};
    if (wants_peer(opt, "loop")) {
      Record r = make_record("flow", "plain-loop", size, type, peer_params);
      r.peer = true;
      r.compare = jacobi_key;
      r.work = px * iters / 1e6;
      r.work_unit = "Mpixel-iteration";
      r.floor_bytes = px * (2.0 * double(pixel_size(type)) + 28.0 * iters);
      r.device = {{"name", "single-threaded C++ Jacobi loop, precomputed derivatives"},
                  {"vendor", ""},
                  {"driver", ""},
                  {"type", "cpu"}};
      const std::string what =
          "flow peer plain-loop N=" + std::to_string(iters) + " " + to_string(type) + " " + size.label;
      measure_peer(run, r, what, [&](Record& r) {
        MemoryProbe probe(nullptr);
        std::vector<float> u, v;
        const Timing t = measure(opt, [&] {
          const auto t0 = clock::now();
          plain_jacobi(e1, e2, W, H, base.alpha, iters, u, v);
          const double ms = ms_since(t0);
          return Sample{ms, ms};
        });
        r.timing = t;
        r.first_run = {{"context_open_ms", nullptr}, {"plan_ms", nullptr}, {"first_call_ms", t.first_call_ms}};
        r.memory = probe.finish(px * 4 * 8);
        if (!ref_u.empty()) r.accuracy = {{"vs_reference_jacobi", flow_diff(ref_u, ref_v, u, v, W, H, 0, 0)}};
      });
    }
    if (wants_peer(opt, "pyoptflow")) {
      Record r = make_record("flow", "pyoptflow", size, type, peer_params);
      r.peer = true;
      r.compare = jacobi_key;
      r.work = px * iters / 1e6;
      r.work_unit = "Mpixel-iteration";
      r.floor_bytes = px * (2.0 * double(pixel_size(type)) + 28.0 * iters);
      run.progress("flow peer pyoptflow N=" + std::to_string(iters) + " " + to_string(type) + " " + size.label);
      std::string dir;
      try {
        if (opt.python.empty() || access(opt.python.c_str(), X_OK) != 0) {
          r.status = "unavailable";
          r.error = "no python interpreter at '" + opt.python + "' (run scripts/bootstrap, or pass --python)";
          run.add(r);
          continue;
        }
        char tmpl[] = "/tmp/daa-bench-pyoptflow-XXXXXX";
        if (!mkdtemp(tmpl)) throw Error(ErrorCategory::io, "mkdtemp failed");
        dir = tmpl;
        write_npy(dir + "/i1.npy", e1, W, H);
        write_npy(dir + "/i2.npy", e2, W, H);
        const int repeat = opt.repetitions > 0 ? std::min(opt.repetitions, 3) : 1;
        const std::string script = std::string(DAA_BENCH_SOURCE_DIR) + "/peers/pyoptflow_hs.py";
        char alpha[64];
        std::snprintf(alpha, sizeof alpha, "%.17g", base.alpha);
        const std::string out = run_capture("'" + opt.python + "' '" + script + "' '" + dir + "' " + alpha + " " +
                                            std::to_string(iters) + " " + std::to_string(repeat));
        const json info = json::parse(out.substr(out.find('{')));
        std::vector<double> ms;
        for (double s : info.at("seconds")) ms.push_back(s * 1000.0);
        Timing t;
        t.first_call_ms = ms.front();
        if (ms.size() > 1) ms.erase(ms.begin());  // the first call apart, as for every measurement
        t.device = stats_of(ms);
        t.repetitions = static_cast<int>(ms.size());
        r.timing = t;
        r.device = {{"name", "pyoptflow " + info.value("pyoptflow", std::string()) + " (numpy " +
                                 info.value("numpy", std::string()) + ", scipy " + info.value("scipy", std::string()) +
                                 ", python " + info.value("python", std::string()) + ")"},
                    {"vendor", "pip"},
                    {"driver", info.value("dtype", std::string())},
                    {"type", "cpu"}};
        r.first_run = {{"context_open_ms", nullptr}, {"plan_ms", nullptr}, {"first_call_ms", t.first_call_ms}};
        r.memory = json{{"host_harness_bytes", px * 4 * 4}, {"rss_before_bytes", nullptr},
                        {"rss_after_bytes", nullptr},       {"hwm_bytes", nullptr},
                        {"device_before_bytes", nullptr},   {"device_current_bytes", nullptr},
                        {"device_peak_bytes", nullptr},     {"note", "the subprocess's own memory is not counted"}};
        if (!ref_u.empty()) {
          const auto pu = read_npy(dir + "/u.npy", std::size_t(W) * H),
                     pv = read_npy(dir + "/v.npy", std::size_t(W) * H);
          // Jacobi spreads a border's influence one pixel per iteration: compare beyond it.
          const int margin = iters + 2;
          r.accuracy = {{"vs_reference_jacobi_aligned", flow_diff(ref_u, ref_v, pu, pv, W, H, margin, 0)},
                        {"vs_reference_jacobi_shifted_1px", flow_diff(ref_u, ref_v, pu, pv, W, H, margin, 1)},
                        {"note",
                         "pyoptflow's derivative stencils are SPEC's, negated and centred one pixel "
                         "up-left (scipy convolve2d 'same' with a 2x2 kernel), with zero padding; "
                         "'shifted_1px' compares its (x+1, y+1) with our (x, y)"}};
        }
        run.add(r);
      } catch (const std::exception& e) {
        run.add(error_record(r, e.what()));
      }
      if (!dir.empty()) std::filesystem::remove_all(dir);
    }
  }
}

}  // namespace daa::bench
