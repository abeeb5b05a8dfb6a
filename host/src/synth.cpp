// host/src/synth.cpp - the synthetic scene generator (daa/synth.h).
//
// A frame is: background(world point of the pixel) + targets, then sensor noise, then
// quantisation, then dead pixels. The background is sky gradient + fractal clouds above a
// (tilted) horizon and a textured, hazy ground below it, all functions of world
// coordinates, so the camera motion moves them rigidly and the true flow is exact. Random
// numbers come from our own splitmix64 / xoshiro256** (std:: distributions differ between
// standard libraries), one independent stream per purpose, frame and row.
#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <type_traits>

#include "daa/context.h"
#include "daa/error.h"
#include "daa/synth.h"

namespace daa {

namespace {

constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------- random numbers

std::uint64_t mix64(std::uint64_t z) {  // splitmix64's finaliser: a good 64-bit hash
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
std::uint64_t hash(std::uint64_t a, std::uint64_t b) { return mix64(a ^ mix64(b + 0x9E3779B97F4A7C15ull)); }
std::uint64_t hash(std::uint64_t a, std::uint64_t b, std::uint64_t c) { return hash(hash(a, b), c); }

// Stream tags: each purpose draws from its own generator, so changing one never shifts another.
enum Stream : std::uint64_t { kTargets = 1, kDead = 2, kNoise = 3, kClouds = 4, kGround = 5 };

/// xoshiro256** seeded through splitmix64.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) {
    for (auto& w : s_) {
      seed += 0x9E3779B97F4A7C15ull;
      w = mix64(seed);
    }
  }
  std::uint64_t next() {
    const std::uint64_t r = rotl(s_[1] * 5, 7) * 9, t = s_[1] << 17;
    s_[2] ^= s_[0], s_[3] ^= s_[1], s_[1] ^= s_[2], s_[0] ^= s_[3], s_[2] ^= t, s_[3] = rotl(s_[3], 45);
    return r;
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int below(int n) { return std::min(n - 1, static_cast<int>(uniform() * n)); }  // [0, n)
  /// Standard normal by Box-Muller (both values used).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - uniform(), u2 = uniform();  // u1 in (0, 1]
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2 * kPi * u2);
    has_spare_ = true;
    return r * std::cos(2 * kPi * u2);
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
  double spare_ = 0;
  bool has_spare_ = false;
};

// ---------------------------------------------------------------- value noise

/// One octave of value noise: hashed lattice values in [0, 1), smoothstep-interpolated. The
/// four corners are cached because neighbouring pixels almost always share a cell.
class Octave {
 public:
  Octave(std::uint64_t seed, double cell_x, double cell_y) : seed_(seed), ix_(1.0 / cell_x), iy_(1.0 / cell_y) {}
  double operator()(double x, double y) {
    const double fx = x * ix_, fy = y * iy_;
    long long cx = static_cast<long long>(fx), cy = static_cast<long long>(fy);
    if (fx < static_cast<double>(cx)) --cx;  // floor without a libm call
    if (fy < static_cast<double>(cy)) --cy;
    if (cx != cx_ || cy != cy_) {
      cx_ = cx, cy_ = cy;
      v00_ = lattice(cx, cy), v10_ = lattice(cx + 1, cy), v01_ = lattice(cx, cy + 1), v11_ = lattice(cx + 1, cy + 1);
    }
    double tx = fx - static_cast<double>(cx), ty = fy - static_cast<double>(cy);
    tx = tx * tx * (3 - 2 * tx);
    ty = ty * ty * (3 - 2 * ty);
    const double a = v00_ + (v10_ - v00_) * tx, b = v01_ + (v11_ - v01_) * tx;
    return a + (b - a) * ty;
  }

 private:
  double lattice(long long x, long long y) const {
    const std::uint64_t key = (static_cast<std::uint64_t>(x) & 0xFFFFFFFFull) | (static_cast<std::uint64_t>(y) << 32);
    return static_cast<double>(hash(seed_, key) >> 11) * 0x1.0p-53;
  }
  std::uint64_t seed_;
  double ix_, iy_;
  long long cx_ = std::numeric_limits<long long>::min(), cy_ = 0;
  double v00_ = 0, v10_ = 0, v01_ = 0, v11_ = 0;
};

/// Fractal noise: octaves halving in size, weights halving; result roughly in [0, 1]
/// around 0.5.
class Fbm {
 public:
  Fbm(std::uint64_t seed, double cell_x, double cell_y, int octaves) {
    double w = 1.0, total = 0.0;
    for (int o = 0; o < octaves; ++o) {
      octaves_.emplace_back(hash(seed, o), cell_x, cell_y);
      weights_.push_back(w);
      total += w;
      w *= 0.5, cell_x *= 0.5, cell_y *= 0.5;
    }
    for (double& x : weights_) x /= total;
  }
  double operator()(double x, double y) {
    double s = 0.0;
    for (std::size_t o = 0; o < octaves_.size(); ++o) s += weights_[o] * octaves_[o](x, y);
    return s;
  }

 private:
  std::vector<Octave> octaves_;
  std::vector<double> weights_;
};

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// ---------------------------------------------------------------- geometry

/// The camera pose of frame k: world = R(-angle) (p - c - offset) + c.
struct Pose {
  double angle = 0, cos_a = 1, sin_a = 0, ox = 0, oy = 0;
};

Pose pose_of(const SynthConfig& c, int k) {
  // Offset D_k = sum_{j<k} R(j r) d (each frame's shift comes after the rotations so far).
  // As complex numbers the sum is e^{i (k-1) r / 2} sin(k r / 2) / sin(r / 2) d: closed form,
  // so a long sequence costs nothing per frame, and exactly k d without rotation.
  Pose p;
  if (c.camera_rotation == 0.0) {
    p.ox = k * c.camera_dx;
    p.oy = k * c.camera_dy;
  } else {
    const double m = std::sin(k * c.camera_rotation / 2) / std::sin(c.camera_rotation / 2);
    const double phi = (k - 1) * c.camera_rotation / 2;
    p.ox = m * (std::cos(phi) * c.camera_dx - std::sin(phi) * c.camera_dy);
    p.oy = m * (std::sin(phi) * c.camera_dx + std::cos(phi) * c.camera_dy);
  }
  p.angle = k * c.camera_rotation;
  p.cos_a = std::cos(p.angle);
  p.sin_a = std::sin(p.angle);
  return p;
}

struct Centre {
  double x, y;
};
Centre centre_of(const SynthConfig& c) { return {(c.width - 1) / 2.0, (c.height - 1) / 2.0}; }

/// World coordinates of pixel position (x, y) in the frame with pose p.
void to_world(const Pose& p, Centre c, double x, double y, double& xw, double& yw) {
  const double dx = x - c.x - p.ox, dy = y - c.y - p.oy;
  xw = p.cos_a * dx + p.sin_a * dy + c.x;
  yw = -p.sin_a * dx + p.cos_a * dy + c.y;
}

// ---------------------------------------------------------------- the background

/// Evaluates the noise-free background at world points. Holds the octave caches, so one
/// per thread of work; cheap to make.
class Background {
 public:
  explicit Background(const SynthConfig& c)
      : cfg_(c),
        centre_(centre_of(c)),
        horizon0_(c.horizon * c.height),
        inv_height_(1.0 / std::max(1, c.height)),
        haze_depth_(0.03 * c.height + 1.0),
        // Clouds: wide, flat cells (512 x 192 px down to 32 x 12), so they read as a layer.
        clouds_(hash(c.seed, kClouds), 512.0, 192.0, 5),
        // Ground: fields and texture, squashed vertically (perspective), down to 8 x 3 px.
        ground_(hash(c.seed, kGround), 128.0, 48.0, 5) {}

  /// Horizon row of world column xw.
  double horizon_world(double xw) const { return horizon0_ + cfg_.horizon_tilt * (xw - centre_.x); }

  double operator()(double xw, double yw) {
    const double h = horizon_world(xw);
    if (yw >= h) {  // ground: textured, hazier (lighter, flatter) towards the horizon
      const double tex = 0.20 + 0.26 * ground_(xw, yw);
      const double haze = std::exp(-(yw - h) / haze_depth_);
      return tex + (0.66 - tex) * haze;
    }
    // Sky: darker upwards, brighter towards the horizon.
    const double elevation = (h - yw) * inv_height_;
    const double sky = 0.52 + 0.30 * std::exp(-elevation / 0.35);
    if (cfg_.clouds <= 0.0) return sky;
    const double n = clouds_(xw, yw);
    const double threshold = 0.66 - 0.22 * cfg_.clouds;
    const double density = cfg_.clouds * smoothstep(threshold, threshold + 0.12, n);
    if (density <= 0.0) return sky;
    // Thick cloud is greyer underneath than its thin, sunlit edges.
    const double cloud = std::max(0.62, 0.93 - 1.2 * std::max(0.0, n - threshold - 0.08));
    return sky + (cloud - sky) * density;
  }

 private:
  const SynthConfig& cfg_;
  Centre centre_;
  double horizon0_, inv_height_, haze_depth_;
  Fbm clouds_, ground_;
};

// ---------------------------------------------------------------- validation

std::string num(double v) {
  std::ostringstream s;
  s.precision(12);
  s << v;
  return s.str();
}

[[noreturn]] void bad(const std::string& message) { throw Error(ErrorCategory::invalid_argument, message); }

void check_int(const std::string& name, long long v, long long lo, long long hi) {
  if (v < lo || v > hi)
    bad(name + " = " + std::to_string(v) + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}
void check_real(const std::string& name, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi)) bad(name + " = " + num(v) + " is outside [" + num(lo) + ", " + num(hi) + "]");
}

void validate(const SynthConfig& c) {
  check_int("config.width", c.width, 1, 65536);
  check_int("config.height", c.height, 1, 65536);
  const long long pixels = static_cast<long long>(c.width) * c.height;
  if (pixels > kSynthMaxPixels)
    bad("config.width x config.height = " + std::to_string(c.width) + " x " + std::to_string(c.height) + " = " +
        std::to_string(pixels) + " pixels is more than " + std::to_string(kSynthMaxPixels) + " (16 MP)");
  if (c.type != PixelType::u8 && c.type != PixelType::u16 && c.type != PixelType::f32)
    bad("config.type = " + std::to_string(static_cast<int>(c.type)) + " is not a pixel type (u8, u16, f32)");
  check_int("config.frames", c.frames, 1, 100000);
  check_real("config.horizon", c.horizon, 0.0, 10.0);
  check_real("config.horizon_tilt", c.horizon_tilt, -10.0, 10.0);
  check_real("config.clouds", c.clouds, 0.0, 1.0);
  check_real("config.noise", c.noise, 0.0, 0.5);
  check_int("config.dead_pixels", c.dead_pixels, 0, std::min<long long>(10000, pixels));
  check_real("config.camera_dx", c.camera_dx, -1000.0, 1000.0);
  check_real("config.camera_dy", c.camera_dy, -1000.0, 1000.0);
  check_real("config.camera_rotation", c.camera_rotation, -0.5, 0.5);
  check_int("config.targets", c.targets, 0, 1000);
  check_int("config.target_list.size()", static_cast<long long>(c.target_list.size()), 0, 1000);
  const double big = 1e6;
  for (std::size_t i = 0; i < c.target_list.size(); ++i) {
    const SynthTarget& t = c.target_list[i];
    const std::string n = "config.target_list[" + std::to_string(i) + "].";
    if (t.shape != SynthTarget::Shape::blob && t.shape != SynthTarget::Shape::wing)
      bad(n + "shape = " + std::to_string(static_cast<int>(t.shape)) + " is not blob or wing");
    if (t.polarity != Polarity::bright && t.polarity != Polarity::dark)
      bad(n + "polarity = " + std::to_string(static_cast<int>(t.polarity)) + " is not bright or dark");
    check_real(n + "x", t.x, -big, big);
    check_real(n + "y", t.y, -big, big);
    check_real(n + "vx", t.vx, -10000.0, 10000.0);
    check_real(n + "vy", t.vy, -10000.0, 10000.0);
    check_real(n + "sigma", t.sigma, 0.3, 32.0);
    check_real(n + "sbr", t.sbr, 1.0, 10.0);
    check_real(n + "angle", t.angle, -100.0, 100.0);
  }
}

// ---------------------------------------------------------------- targets

/// Wing silhouette in the target's own frame: a thin bar of half-span L with a short,
/// rounder fuselage in the middle (an aircraft seen nearly head-on).
struct WingShape {
  double half_span, half_thickness, fuselage_rx, fuselage_ry;
  explicit WingShape(double sigma) {
    half_span = 3.0 * sigma;
    half_thickness = std::max(0.35, 0.18 * half_span);
    fuselage_rx = std::max(0.5, 0.3 * half_span);
    fuselage_ry = std::max(0.7, 0.45 * half_span);
  }
  /// Contrast of the silhouette at (u, v): 1 on the fuselage, kWingContrast on the wing
  /// only (thin wings pass some light, and it keeps the darkest or brightest pixel at the
  /// fuselage, where the truth puts the target), 0 outside.
  static constexpr double kWingContrast = 0.55;
  double contrast(double u, double v) const {
    const double a = u / fuselage_rx, b = v / fuselage_ry;
    if (a * a + b * b <= 1.0) return 1.0;
    return std::abs(u) <= half_span && std::abs(v) <= half_thickness ? kWingContrast : 0.0;
  }
  double extent() const { return std::max(half_span, fuselage_ry) + 1.5; }
};

/// Adds target t, centred at (x, y) of the frame, onto the noise-free float frame `img`,
/// with peak deviation `amp` (f units, signed by polarity) from the local background.
void draw_target(std::vector<float>& img, int W, int H, const SynthTarget& t, double x, double y, double amp) {
  if (t.shape == SynthTarget::Shape::blob) {
    // Point-sampled Gaussian: the K3 model sampled at pixel centres, peak amp at the centre.
    const int R = static_cast<int>(std::ceil(4.5 * t.sigma)) + 1;
    const int x0 = std::max(0, static_cast<int>(std::floor(x)) - R),
              x1 = std::min(W - 1, static_cast<int>(std::floor(x)) + R + 1);
    const int y0 = std::max(0, static_cast<int>(std::floor(y)) - R),
              y1 = std::min(H - 1, static_cast<int>(std::floor(y)) + R + 1);
    const double k = 1.0 / (2.0 * t.sigma * t.sigma);
    for (int yy = y0; yy <= y1; ++yy)
      for (int xx = x0; xx <= x1; ++xx) {
        const double dx = xx - x, dy = yy - y;
        img[static_cast<std::size_t>(yy) * W + xx] += static_cast<float>(amp * std::exp(-(dx * dx + dy * dy) * k));
      }
    return;
  }
  // Wing: contrast-weighted coverage by 5 x 5 supersampling (anti-aliased), scaled so the
  // strongest pixel deviates by exactly amp (the SBR is peak over background).
  const WingShape s(t.sigma);
  const int R = static_cast<int>(std::ceil(s.extent()));
  const int bx = static_cast<int>(std::floor(x)) - R, by = static_cast<int>(std::floor(y)) - R, n = 2 * R + 2;
  std::vector<double> cov(static_cast<std::size_t>(n) * n, 0.0);
  const double ca = std::cos(t.angle), sa = std::sin(t.angle);
  constexpr int kSub = 5;
  double peak = 0.0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      double sum = 0;
      for (int sj = 0; sj < kSub; ++sj)
        for (int si = 0; si < kSub; ++si) {
          const double dx = bx + i + (si + 0.5) / kSub - 0.5 - x, dy = by + j + (sj + 0.5) / kSub - 0.5 - y;
          sum += s.contrast(ca * dx + sa * dy, -sa * dx + ca * dy);
        }
      cov[static_cast<std::size_t>(j) * n + i] = sum / (kSub * kSub);
      peak = std::max(peak, cov[static_cast<std::size_t>(j) * n + i]);
    }
  if (peak <= 0.0) return;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int xx = bx + i, yy = by + j;
      const double c = cov[static_cast<std::size_t>(j) * n + i];
      if (c > 0.0 && xx >= 0 && xx < W && yy >= 0 && yy < H)
        img[static_cast<std::size_t>(yy) * W + xx] += static_cast<float>(amp * c / peak);
    }
}

double peak_amplitude(const SynthTarget& t, double background) {
  const double a = (t.sbr - 1.0) * background;
  return t.polarity == Polarity::bright ? a : -a;
}

void place_random_targets(SynthScene& scene) {
  const SynthConfig& c = scene.config;
  Rng rng(hash(c.seed, kTargets));
  Background bg(c);
  const int W = c.width, H = c.height;
  const double mx = std::min(16.0, (W - 1) / 2.0), my = std::min(16.0, (H - 1) / 2.0);
  const int last = c.frames - 1;
  auto in_sky = [&](double x, double y, int k) {
    return x >= mx && x <= W - 1 - mx && y >= my && y <= H - 1 - my && !scene.is_ground(x, y + my, k);
  };
  for (int i = 0; i < c.targets; ++i) {
    SynthTarget t;
    for (int attempt = 0;; ++attempt) {
      // Every attempt draws the same number of values, so the sequence is fixed by the seed.
      t.shape = rng.uniform() < 2.0 / 3.0 ? SynthTarget::Shape::blob : SynthTarget::Shape::wing;
      t.polarity = rng.uniform() < 2.0 / 3.0 ? Polarity::dark : Polarity::bright;
      t.sigma = t.shape == SynthTarget::Shape::blob ? rng.uniform(0.8, 1.8) : rng.uniform(1.5, 2.4) / 3.0;
      t.angle = t.shape == SynthTarget::Shape::wing ? rng.uniform(-0.3, 0.3) : 0.0;
      t.sbr = rng.uniform(kRandomSbrMin, kRandomSbrMax);
      const double speed = rng.uniform(0.5, 3.0), heading = rng.uniform(0.0, 2 * kPi);
      t.vx = speed * std::cos(heading);
      t.vy = speed * std::sin(heading);
      t.x = rng.uniform(mx, std::max(mx, W - 1 - mx));
      const double top = std::min(H - 1 - my, scene.horizon_row(t.x) - 2 * my);
      t.y = rng.uniform(my, std::max(my, top));
      bool ok = in_sky(t.x, t.y, 0) && in_sky(t.x + last * t.vx, t.y + last * t.vy, last) &&
                in_sky(t.x + last / 2 * t.vx, t.y + last / 2 * t.vy, last / 2);
      for (const SynthTarget& o : scene.targets) ok = ok && std::hypot(o.x - t.x, o.y - t.y) >= 24.0;
      if (ok || attempt >= 200) {
        if (!ok) t.vx = t.vy = 0;  // a crowded or tiny frame: keep the last draw, standing still
        break;
      }
    }
    // A bright target must not clip at full scale; where it would, make it dark.
    const double b = bg(t.x, t.y);
    if (t.polarity == Polarity::bright && b * t.sbr > 0.97) {
      if (0.97 / b >= kRandomSbrMin)
        t.sbr = std::min(t.sbr, 0.97 / b);
      else
        t.polarity = Polarity::dark;
    }
    scene.targets.push_back(t);
  }
}

void place_dead_pixels(SynthScene& scene) {
  const SynthConfig& c = scene.config;
  Rng rng(hash(c.seed, kDead));
  std::set<std::pair<int, int>> used;
  for (int i = 0; i < c.dead_pixels; ++i) {
    int x = 0, y = 0;
    for (int attempt = 0; attempt < 1000; ++attempt) {
      x = rng.below(c.width);
      y = rng.below(c.height);
      bool clear = used.count({x, y}) == 0;
      // Keep clear of the targets' start (where they are easy to tell apart), if there is room.
      for (const SynthTarget& t : scene.targets)
        clear = clear && (attempt >= 50 || std::hypot(t.x - x, t.y - y) > 10.0);
      if (clear) break;
    }
    if (used.count({x, y})) {  // dense request on a tiny frame: first free pixel in raster order
      for (int p = 0; p < c.width * c.height && used.count({x, y}); ++p) x = p % c.width, y = p / c.width;
    }
    used.insert({x, y});
    scene.dead_pixels.push_back(Point{x, y});
    scene.dead_pixel_high.push_back(rng.uniform() < 0.5);
  }
}

template <class T>
void quantise_row(const float* src, T* dst, int n, double scale) {
  for (int x = 0; x < n; ++x) {
    const double v = std::clamp(static_cast<double>(src[x]), 0.0, 1.0);
    if constexpr (std::is_same_v<T, float>)
      dst[x] = static_cast<float>(v);
    else
      dst[x] = static_cast<T>(v * scale + 0.5);
  }
}

}  // namespace

// ---------------------------------------------------------------- SynthScene

double SynthScene::horizon_row(double x) const { return horizon_row(x, 0); }

double SynthScene::horizon_row(double x, int frame) const {
  // Ground iff g(world) = yw - h0 - tilt (xw - cx) >= 0; g is linear in the frame position,
  // g = alpha x + beta y + gamma: solve g = 0 for y.
  const Pose p = pose_of(config, frame);
  const Centre c = centre_of(config);
  const double h0 = config.horizon * config.height, t = config.horizon_tilt;
  // xw = cos dx + sin dy + cx, yw = -sin dx + cos dy + cy, with dx = x - cx - ox, dy = y - cy - oy.
  const double alpha = -p.sin_a - t * p.cos_a, beta = p.cos_a - t * p.sin_a;
  if (!(beta > 1e-12)) return std::numeric_limits<double>::quiet_NaN();
  const double dx = x - c.x - p.ox;
  // g = alpha dx + beta dy + (cy - h0); dy = y - cy - oy.
  const double dy = -(alpha * dx + (c.y - h0)) / beta;
  return dy + c.y + p.oy;
}

bool SynthScene::is_ground(double x, double y, int frame) const {
  const Pose p = pose_of(config, frame);
  const Centre c = centre_of(config);
  double xw, yw;
  to_world(p, c, x, y, xw, yw);
  return yw >= config.horizon * config.height + config.horizon_tilt * (xw - c.x);
}

void SynthScene::background_flow(double x, double y, double& u, double& v) const {
  const Centre c = centre_of(config);
  const double ca = std::cos(config.camera_rotation), sa = std::sin(config.camera_rotation);
  const double dx = x - c.x, dy = y - c.y;
  u = ca * dx - sa * dy + c.x + config.camera_dx - x;
  v = sa * dx + ca * dy + c.y + config.camera_dy - y;
}

HostImage SynthScene::sky_mask(int frame) const {
  check_int("frame", frame, 0, config.frames - 1);
  HostImage m(PixelType::u8, config.width, config.height);
  const Pose p = pose_of(config, frame);
  const Centre c = centre_of(config);
  const double h0 = config.horizon * config.height;
  for (int y = 0; y < config.height; ++y) {
    std::uint8_t* row = m.row<std::uint8_t>(y);
    for (int x = 0; x < config.width; ++x) {
      double xw, yw;
      to_world(p, c, x, y, xw, yw);
      row[x] = yw >= h0 + config.horizon_tilt * (xw - c.x) ? 0 : 255;
    }
  }
  return m;
}

HostImage SynthScene::render_frame(int frame) const {
  check_int("frame", frame, 0, config.frames - 1);
  const SynthConfig& c = config;
  const int W = c.width, H = c.height;
  const Pose pose = pose_of(c, frame);
  const Centre centre = centre_of(c);
  Background bg(c);

  // 1. Noise-free background, in f units.
  std::vector<float> img(static_cast<std::size_t>(W) * H);
  for (int y = 0; y < H; ++y) {
    float* row = img.data() + static_cast<std::size_t>(y) * W;
    for (int x = 0; x < W; ++x) {
      double xw, yw;
      to_world(pose, centre, x, y, xw, yw);
      row[x] = static_cast<float>(bg(xw, yw));
    }
  }
  // 2. Targets, each against the background at its own centre.
  for (std::size_t i = 0; i < targets.size(); ++i) {
    const SynthTarget& t = targets[i];
    const double x = t.x + frame * t.vx, y = t.y + frame * t.vy;
    const double reach = 5.0 * t.sigma + 8.0;
    if (x < -reach || y < -reach || x > W - 1 + reach || y > H - 1 + reach) continue;
    double xw, yw;
    to_world(pose, centre, x, y, xw, yw);
    draw_target(img, W, H, t, x, y, peak_amplitude(t, bg(xw, yw)));
  }
  // 3. Sensor noise (one stream per frame and row), 4. quantisation.
  HostImage out(c.type, W, H);
  const double scale = pixel_scale(c.type);
  for (int y = 0; y < H; ++y) {
    float* row = img.data() + static_cast<std::size_t>(y) * W;
    if (c.noise > 0.0) {
      Rng rng(hash(c.seed, kNoise, (static_cast<std::uint64_t>(frame) << 32) | static_cast<std::uint32_t>(y)));
      for (int x = 0; x < W; ++x) row[x] = static_cast<float>(row[x] + c.noise * rng.normal());
    }
    switch (c.type) {
      case PixelType::u8:
        quantise_row(row, out.row<std::uint8_t>(y), W, scale);
        break;
      case PixelType::u16:
        quantise_row(row, out.row<std::uint16_t>(y), W, scale);
        break;
      case PixelType::f32:
        quantise_row(row, out.row<float>(y), W, scale);
        break;
    }
  }
  // 5. Dead pixels: the sensor's, so the same place in every frame.
  for (std::size_t i = 0; i < dead_pixels.size(); ++i) {
    const int x = dead_pixels[i].x, y = dead_pixels[i].y;
    const bool high = dead_pixel_high[i];
    switch (c.type) {
      case PixelType::u8:
        out.at<std::uint8_t>(x, y) = high ? 255 : 0;
        break;
      case PixelType::u16:
        out.at<std::uint16_t>(x, y) = high ? 65535 : 0;
        break;
      case PixelType::f32:
        out.at<float>(x, y) = high ? 1.0f : 0.0f;
        break;
    }
  }
  return out;
}

// ---------------------------------------------------------------- public functions

SynthScene plan_synth(const SynthConfig& config) {
  validate(config);
  SynthScene scene;
  scene.config = config;
  if (!config.target_list.empty())
    scene.targets = config.target_list;
  else
    place_random_targets(scene);
  place_dead_pixels(scene);
  Background bg(scene.config);
  const Centre centre = centre_of(scene.config);
  scene.truth.reserve(static_cast<std::size_t>(config.frames) * scene.targets.size());
  for (int k = 0; k < config.frames; ++k) {
    const Pose pose = pose_of(scene.config, k);
    for (std::size_t i = 0; i < scene.targets.size(); ++i) {
      const SynthTarget& t = scene.targets[i];
      SynthTruth tr;
      tr.frame = k;
      tr.id = static_cast<int>(i);
      tr.x = t.x + k * t.vx;
      tr.y = t.y + k * t.vy;
      tr.sbr = t.sbr;
      tr.polarity = t.polarity;
      tr.shape = t.shape;
      tr.in_frame = tr.x >= 0 && tr.x <= config.width - 1 && tr.y >= 0 && tr.y <= config.height - 1;
      double xw, yw;
      to_world(pose, centre, tr.x, tr.y, xw, yw);
      tr.above_horizon = !scene.is_ground(tr.x, tr.y, k);
      tr.visible = tr.in_frame && tr.above_horizon;
      tr.background = bg(xw, yw);
      scene.truth.push_back(tr);
    }
  }
  return scene;
}

SynthScene synthesize(const SynthConfig& config) {
  SynthScene scene = plan_synth(config);
  const double bytes = static_cast<double>(config.width) * config.height * pixel_size(config.type) * config.frames;
  constexpr double kLimit = 4.0 * 1024 * 1024 * 1024;
  if (bytes > kLimit)
    bad("config.frames = " + std::to_string(config.frames) + ": " + std::to_string(config.frames) + " frames of " +
        to_string(config.type) + " " + std::to_string(config.width) + "x" + std::to_string(config.height) + " need " +
        num(bytes / (1 << 20)) + " MiB, more than synthesize() holds (4096 MiB); use plan_synth() and render_frame()");
  scene.frames.reserve(config.frames);
  for (int k = 0; k < config.frames; ++k) scene.frames.push_back(scene.render_frame(k));
  return scene;
}

void write_truth_json(const std::string& path, const SynthScene& scene, const std::vector<std::string>& frame_files) {
  using nlohmann::json;
  const SynthConfig& c = scene.config;
  if (!frame_files.empty() && frame_files.size() != static_cast<std::size_t>(c.frames))
    bad("frame_files.size() = " + std::to_string(frame_files.size()) +
        " must be 0 or config.frames = " + std::to_string(c.frames));
  auto shape = [](SynthTarget::Shape s) { return s == SynthTarget::Shape::blob ? "blob" : "wing"; };
  const Centre centre = centre_of(c);
  json j;
  j["generator"] = "daa synth";
  j["version"] = version();
  j["conventions"] =
      "pixel centres at integer (x, y), x right, y down; intensities f(I) in [0, 1]; targets at "
      "(x + k vx, y + k vy) in frame k; sbr = peak deviation from the noise-free local background b, "
      "over b (SPEC eq. 3)";
  json cfg = {{"width", c.width},
              {"height", c.height},
              {"type", to_string(c.type)},
              {"seed", c.seed},
              {"frames", c.frames},
              {"horizon", c.horizon},
              {"horizon_tilt", c.horizon_tilt},
              {"clouds", c.clouds},
              {"noise", c.noise},
              {"dead_pixels", c.dead_pixels},
              {"camera_dx", c.camera_dx},
              {"camera_dy", c.camera_dy},
              {"camera_rotation", c.camera_rotation},
              {"targets", c.targets},
              {"explicit_targets", !c.target_list.empty()},
              {"random_sbr_range", {kRandomSbrMin, kRandomSbrMax}}};
  j["config"] = cfg;
  j["targets"] = json::array();
  for (std::size_t i = 0; i < scene.targets.size(); ++i) {
    const SynthTarget& t = scene.targets[i];
    j["targets"].push_back({{"id", i},
                            {"shape", shape(t.shape)},
                            {"polarity", to_string(t.polarity)},
                            {"x", t.x},
                            {"y", t.y},
                            {"vx", t.vx},
                            {"vy", t.vy},
                            {"sigma", t.sigma},
                            {"sbr", t.sbr},
                            {"angle", t.angle}});
  }
  j["camera"] = {
      {"dx", c.camera_dx}, {"dy", c.camera_dy}, {"rotation", c.camera_rotation}, {"centre", {centre.x, centre.y}}};
  j["background_flow"] = {
      {"model", "rotation by r about the centre (cx, cy), then shift (dx, dy), from every frame to the next"},
      {"u", "cos(r) (x - cx) - sin(r) (y - cy) + cx + dx - x"},
      {"v", "sin(r) (x - cx) + cos(r) (y - cy) + cy + dy - y"},
      {"r", c.camera_rotation},
      {"cx", centre.x},
      {"cy", centre.y},
      {"dx", c.camera_dx},
      {"dy", c.camera_dy}};
  j["dead_pixels"] = json::array();
  for (std::size_t i = 0; i < scene.dead_pixels.size(); ++i)
    j["dead_pixels"].push_back({{"x", scene.dead_pixels[i].x},
                                {"y", scene.dead_pixels[i].y},
                                {"stuck", scene.dead_pixel_high[i] ? "high" : "low"}});
  j["frames"] = json::array();
  const std::size_t n = scene.targets.size();
  for (int k = 0; k < c.frames; ++k) {
    const Pose p = pose_of(c, k);
    json f = {{"index", k},
              {"camera_offset", {p.ox, p.oy}},
              {"camera_angle", p.angle},
              {"horizon_row_first_column", scene.horizon_row(0, k)},
              {"horizon_row_last_column", scene.horizon_row(c.width - 1, k)}};
    if (!frame_files.empty()) f["file"] = frame_files[k];
    f["targets"] = json::array();
    for (std::size_t i = 0; i < n && static_cast<std::size_t>(k) * n + i < scene.truth.size(); ++i) {
      const SynthTruth& t = scene.truth[static_cast<std::size_t>(k) * n + i];
      f["targets"].push_back({{"id", t.id},
                              {"x", t.x},
                              {"y", t.y},
                              {"sbr", t.sbr},
                              {"polarity", to_string(t.polarity)},
                              {"shape", shape(t.shape)},
                              {"visible", t.visible},
                              {"in_frame", t.in_frame},
                              {"above_horizon", t.above_horizon},
                              {"background", t.background}});
    }
    j["frames"].push_back(std::move(f));
  }

  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw Error(ErrorCategory::io, "cannot write ground truth '" + path + "'");
    out << j.dump(2) << "\n";
    out.close();
    if (!out) {
      std::remove(tmp.c_str());
      throw Error(ErrorCategory::io, "writing ground truth '" + path + "' failed");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw Error(ErrorCategory::io, "cannot write ground truth '" + path + "'");
  }
}

}  // namespace daa
