// bench/bench_fit.cpp - K3 on every backend, on windows holding planted Gaussians of known
// parameters, and its peer: Eigen's Levenberg-Marquardt (unsupported/Eigen/NonLinearOptimization)
// fitting the same model on the same windows. Both report fits/s and the parameter error
// against the truth. Floor: per fit read the (2r+1)^2 window once.
#include <Eigen/Core>
#include <cmath>
#include <random>
#include <unsupported/Eigen/NonLinearOptimization>

#include "bench_common.h"

namespace daa::bench {

namespace {

struct Truth {
  int x, y;
  double sx, sy, b, s;
};

struct Planted {
  HostImage frame;
  std::vector<Truth> truth;
  std::vector<Point> at;
};

// A flat sky at b = 0.35 with Gaussians of known sigma (off the grid) and amplitude on a
// 32 px lattice: no window (15 px) sees a neighbour's tail (4 sigma <= 14 px).
Planted plant(PixelType type, int W, int H, int count, std::uint64_t seed) {
  Planted p;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> sig(0.8, 3.5), peak(0.1, 0.4), coin(0, 1);
  std::normal_distribution<double> noise(0.0, 0.003);
  const double b = 0.35, pi = 3.14159265358979323846;
  for (int y = 16; y < H && int(p.truth.size()) < count; y += 32)
    for (int x = 16; x < W && int(p.truth.size()) < count; x += 32) {
      const double sx = sig(rng), sy = sig(rng), h = peak(rng) * (coin(rng) < 0.5 ? -1 : 1);
      p.truth.push_back({x, y, sx, sy, b, h * 2 * pi * sx * sy});
    }
  if (p.truth.empty()) p.truth.push_back({W / 2, H / 2, 1.5, 1.5, b, 0.2 * 2 * pi * 1.5 * 1.5});
  std::vector<float> f(std::size_t(W) * H);
  for (auto& v : f) v = static_cast<float>(b + noise(rng));
  for (const auto& t : p.truth) {
    for (int y = std::max(0, t.y - 15); y <= std::min(H - 1, t.y + 15); ++y)
      for (int x = std::max(0, t.x - 15); x <= std::min(W - 1, t.x + 15); ++x) {
        const double dx = x - t.x, dy = y - t.y;
        f[std::size_t(y) * W + x] += static_cast<float>(
            t.s * std::exp(-dx * dx / (2 * t.sx * t.sx) - dy * dy / (2 * t.sy * t.sy)) / (2 * pi * t.sx * t.sy));
      }
    p.at.push_back({t.x, t.y});
  }
  p.frame = HostImage(type, W, H);
  const double scale = pixel_scale(type);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double v = std::clamp(double(f[std::size_t(y) * W + x]), 0.0, 1.0);
      if (type == PixelType::u8) p.frame.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::lround(v * scale));
      if (type == PixelType::u16) p.frame.at<std::uint16_t>(x, y) = static_cast<std::uint16_t>(std::lround(v * scale));
      if (type == PixelType::f32) p.frame.at<float>(x, y) = static_cast<float>(v);
    }
  return p;
}

double fI(const HostImage& im, int x, int y) {
  x = std::clamp(x, 0, im.width() - 1);
  y = std::clamp(y, 0, im.height() - 1);
  switch (im.type()) {
    case PixelType::u8:
      return im.at<std::uint8_t>(x, y) / 255.0;
    case PixelType::u16:
      return im.at<std::uint16_t>(x, y) / 65535.0;
    case PixelType::f32:
      return im.at<float>(x, y);
  }
  return 0;
}

struct Estimate {
  double sx, sy, b, s;
};

json errors_json(const std::vector<Truth>& truth, const std::vector<Estimate>& est) {
  std::vector<double> esx, esy, eb, es;
  for (std::size_t i = 0; i < truth.size() && i < est.size(); ++i) {
    esx.push_back(std::fabs(est[i].sx - truth[i].sx));
    esy.push_back(std::fabs(est[i].sy - truth[i].sy));
    eb.push_back(std::fabs(est[i].b - truth[i].b));
    es.push_back(std::fabs(est[i].s - truth[i].s) / std::fabs(truth[i].s));
  }
  auto q = [](std::vector<double> v) {
    const Stats s = stats_of(std::move(v));
    return json{{"median", s.median}, {"p90", s.p90}, {"max", s.max}};
  };
  return {
      {"fits", est.size()}, {"sigma_x_abs_px", q(esx)}, {"sigma_y_abs_px", q(esy)}, {"b_abs", q(eb)}, {"s_rel", q(es)}};
}

// The model of SPEC K3 around the window's centre (u0, v0): G = b + s exp(..) / (2 pi sx sy).
struct GaussFunctor {
  using Scalar = double;
  enum { InputsAtCompileTime = Eigen::Dynamic, ValuesAtCompileTime = Eigen::Dynamic };
  using InputType = Eigen::VectorXd;
  using ValueType = Eigen::VectorXd;
  using JacobianType = Eigen::MatrixXd;
  const std::vector<double>* V = nullptr;
  int r = 7, u0 = 0, v0 = 0;
  int inputs() const { return 4; }
  int values() const { return (2 * r + 1) * (2 * r + 1); }
  int operator()(const Eigen::VectorXd& p, Eigen::VectorXd& f) const {
    const double sx = p[0], sy = p[1], pi = 3.14159265358979323846;
    int k = 0;
    for (int v = -r; v <= r; ++v)
      for (int u = -r; u <= r; ++u, ++k) {
        const double x = u - u0, y = v - v0;
        const double T = std::exp(-x * x / (2 * sx * sx) - y * y / (2 * sy * sy)) / (2 * pi * sx * sy);
        f[k] = p[2] + p[3] * T - (*V)[k];
      }
    return 0;
  }
  int df(const Eigen::VectorXd& p, Eigen::MatrixXd& J) const {
    const double sx = p[0], sy = p[1], s = p[3], pi = 3.14159265358979323846;
    int k = 0;
    for (int v = -r; v <= r; ++v)
      for (int u = -r; u <= r; ++u, ++k) {
        const double x = u - u0, y = v - v0;
        const double T = std::exp(-x * x / (2 * sx * sx) - y * y / (2 * sy * sy)) / (2 * pi * sx * sy);
        J(k, 0) = s * T * (x * x / (sx * sx * sx) - 1 / sx);
        J(k, 1) = s * T * (y * y / (sy * sy * sy) - 1 / sy);
        J(k, 2) = 1;
        J(k, 3) = T;
      }
    return 0;
  }
};

// Eigen's LM from a generic start (what a user of Eigen would write): centre by the same
// argmax rule as SPEC, b from the window mean, sigma at the grid's middle, s from the peak.
Estimate eigen_fit(const HostImage& im, Point c, int r, double sigma_mid) {
  const int n = 2 * r + 1;
  std::vector<double> V(std::size_t(n) * n);
  double mean = 0;
  for (int v = -r, k = 0; v <= r; ++v)
    for (int u = -r; u <= r; ++u, ++k) mean += (V[k] = fI(im, c.x + u, c.y + v));
  mean /= double(V.size());
  int best = 0;
  for (int k = 1; k < int(V.size()); ++k)
    if (std::fabs(V[k] - mean) > std::fabs(V[best] - mean)) best = k;
  GaussFunctor f;
  f.V = &V;
  f.r = r;
  f.u0 = best % n - r;
  f.v0 = best / n - r;
  Eigen::VectorXd p(4);
  const double pi = 3.14159265358979323846;
  p << sigma_mid, sigma_mid, mean, (V[best] - mean) * 2 * pi * sigma_mid * sigma_mid;
  Eigen::LevenbergMarquardt<GaussFunctor> lm(f);
  lm.minimize(p);
  return {std::fabs(p[0]), std::fabs(p[1]), p[2], p[3]};
}

}  // namespace

void bench_fit(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type) {
  const Options& opt = run.options();
  const Planted planted = plant(type, size.width, size.height, opt.fits, 0xF17u + size.width);
  const double nfits = double(planted.at.size());
  const FitParams base{};
  const double window_bytes = double((2 * base.r + 1) * (2 * base.r + 1)) * double(pixel_size(type));
  std::string lm_key;

  for (int refine : {0, 10}) {
    FitParams fp = base;
    fp.refine = refine;
    const json params{{"r", fp.r},
                      {"sigma_min", fp.sigma_min},
                      {"sigma_step", fp.sigma_step},
                      {"sigma_count", fp.sigma_count},
                      {"refine", fp.refine},
                      {"windows", planted.at.size()}};
    for (const auto& name : ordered_backends(ctxs)) {
      auto& oc = ctxs.at(name);
      Record r = make_record("fit", name, size, type, params);
      r.work = nfits;
      r.work_unit = "fit";
      r.floor_bytes = nfits * window_bytes;
      if (refine == 10) lm_key = compare_key(r);
      const std::string what =
          "fit " + name + " refine=" + std::to_string(refine) + " " + to_string(type) + " " + size.label;
      measure_backend(run, oc, r, what, [&](Context& ctx, Record& r) {
        MemoryProbe probe(&ctx);
        const auto tp = clock::now();
        FitPlan plan = ctx.make_fit_plan(fp);
        const double plan_ms = ms_since(tp);
        Image frame = ctx.create_image(type, size.width, size.height);
        std::vector<Fit> fits;
        const Timing t = measure(opt, [&] {
          const auto t0 = clock::now();
          ctx.upload(planted.frame.view(), frame);
          const auto t1 = clock::now();
          fits = ctx.fit(frame, planted.at, plan);
          const double dev = ms_since(t1);
          return Sample{dev, ms_since(t0)};
        });
        r.timing = t;
        r.first_run = first_run_json(oc, plan_ms, t.first_call_ms);
        r.memory = probe.finish(bytes_of(planted.frame) + fits.size() * sizeof(Fit));
        std::vector<Estimate> est;
        int centred = 0;
        for (const auto& f : fits) {
          est.push_back({f.descriptor[2], f.descriptor[3], f.descriptor[0], f.descriptor[1]});
          centred += (f.u0 == 0 && f.v0 == 0);
        }
        r.accuracy = errors_json(planted.truth, est);
        r.accuracy["centre_found_fraction"] = fits.empty() ? 0.0 : double(centred) / double(fits.size());
      });
    }
  }

  if (wants_peer(opt, "eigen")) {
    const json params{{"r", base.r},
                      {"model", "SPEC K3 G(x,y; sx, sy, b, s)"},
                      {"solver", "Eigen::LevenbergMarquardt, analytic Jacobian, default tolerances"},
                      {"start", "sigma = grid middle, b = window mean, s from the peak"},
                      {"windows", planted.at.size()}};
    Record r = make_record("fit", "eigen-lm", size, type, params);
    r.peer = true;
    r.compare = lm_key;  // like for like: our fit with 10 LM refinement steps
    r.work = nfits;
    r.work_unit = "fit";
    r.floor_bytes = nfits * window_bytes;
    r.device = {{"name", "Eigen " + std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) +
                             "." + std::to_string(EIGEN_MINOR_VERSION) + " LM, single thread"},
                {"vendor", "Eigen"},
                {"driver", ""},
                {"type", "cpu"}};
    const std::string what = "fit peer eigen-lm " + std::string(to_string(type)) + " " + size.label;
    measure_peer(run, r, what, [&](Record& r) {
      MemoryProbe probe(nullptr);
      const double mid = base.sigma_min + 0.5 * (base.sigma_count - 1) * base.sigma_step;
      std::vector<Estimate> est;
      const Timing t = measure(opt, [&] {
        const auto t0 = clock::now();
        est.clear();
        for (const auto& c : planted.at) est.push_back(eigen_fit(planted.frame, c, base.r, mid));
        const double ms = ms_since(t0);
        return Sample{ms, ms};
      });
      r.timing = t;
      r.first_run = {{"context_open_ms", nullptr}, {"plan_ms", nullptr}, {"first_call_ms", t.first_call_ms}};
      r.memory = probe.finish(est.size() * sizeof(Estimate));
      r.accuracy = errors_json(planted.truth, est);
    });
  }
}

}  // namespace daa::bench
