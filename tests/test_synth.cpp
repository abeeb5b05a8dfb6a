// The synthetic scene generator (daa/synth.h) against facts measured on its own output:
// determinism, sizes and types, targets where the truth says with the SBR asked for, dead
// pixels, the camera's true flow, the ground-truth file, and bad configurations.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "harness.h"

namespace daa {
namespace {

double px(const HostImage& im, int x, int y) {
  switch (im.type()) {
    case PixelType::u8:
      return im.at<std::uint8_t>(x, y) / 255.0;
    case PixelType::u16:
      return im.at<std::uint16_t>(x, y) / 65535.0;
    default:
      return im.at<float>(x, y);
  }
}

bool same_bytes(const HostImage& a, const HostImage& b) {
  return a.type() == b.type() && a.width() == b.width() && a.height() == b.height() &&
         std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}

std::string where(std::uint64_t seed, const std::string& what) { return test::trace("synth", seed, what); }

/// A small scene with everything on (clouds, ground, noise, dead pixels, random targets,
/// a moving camera).
SynthConfig busy_config(std::uint64_t seed, PixelType type, int w, int h) {
  SynthConfig c;
  c.width = w;
  c.height = h;
  c.type = type;
  c.seed = seed;
  c.frames = 3;
  c.horizon_tilt = 0.05;
  c.camera_dx = 1.5;
  c.camera_dy = -0.5;
  c.camera_rotation = 0.001;
  c.dead_pixels = static_cast<int>(std::min<long long>(8, static_cast<long long>(w) * h));
  return c;
}

TEST(Synth, SameSeedSameBytesOtherSeedOtherBytes) {
  const std::uint64_t seed = test::fresh_seed();
  for (PixelType t : test::kAllTypes) {
    SCOPED_TRACE(where(seed, to_string(t)));
    const SynthScene a = synthesize(busy_config(seed, t, 257, 131));
    const SynthScene b = synthesize(busy_config(seed, t, 257, 131));
    const SynthScene c = synthesize(busy_config(seed + 1, t, 257, 131));
    ASSERT_EQ(a.frames.size(), 3u);
    for (std::size_t k = 0; k < a.frames.size(); ++k) {
      EXPECT_TRUE(same_bytes(a.frames[k], b.frames[k]))
          << "frame " << k << ": " << test::bit_difference(a.frames[k], b.frames[k]);
      EXPECT_FALSE(same_bytes(a.frames[k], c.frames[k])) << "frame " << k << " did not change with the seed";
      // render_frame() is the same function synthesize() uses: no hidden state between frames.
      EXPECT_TRUE(same_bytes(a.frames[k], a.render_frame(static_cast<int>(k))));
    }
    ASSERT_EQ(a.truth.size(), b.truth.size());
    for (std::size_t i = 0; i < a.truth.size(); ++i) {
      EXPECT_EQ(a.truth[i].x, b.truth[i].x);
      EXPECT_EQ(a.truth[i].y, b.truth[i].y);
    }
    EXPECT_NE(a.targets[0].x, c.targets[0].x);
    // Frames differ from each other (noise and motion), too.
    EXPECT_FALSE(same_bytes(a.frames[0], a.frames[1]));
  }
}

TEST(Synth, EverySizeAndType) {
  const std::uint64_t seed = test::fresh_seed();
  std::vector<std::pair<int, int>> sizes = test::odd_sizes();
  sizes.push_back({1, 1000});
  sizes.push_back({1000, 1});
  for (PixelType t : test::kAllTypes)
    for (auto [w, h] : sizes) {
      SCOPED_TRACE(where(seed, std::string(to_string(t)) + " " + std::to_string(w) + "x" + std::to_string(h)));
      const SynthConfig cfg = busy_config(seed, t, w, h);
      const SynthScene s = synthesize(cfg);
      ASSERT_EQ(s.frames.size(), 3u);
      for (const HostImage& f : s.frames) {
        EXPECT_EQ(f.type(), t);
        EXPECT_EQ(f.width(), w);
        EXPECT_EQ(f.height(), h);
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x) {
            const double v = px(f, x, y);
            ASSERT_TRUE(std::isfinite(v) && v >= 0.0 && v <= 1.0) << "pixel (" << x << ", " << y << ") = " << v;
          }
      }
      EXPECT_EQ(s.targets.size(), 6u);
      EXPECT_EQ(s.truth.size(), 3u * s.targets.size());
      EXPECT_EQ(s.dead_pixels.size(), static_cast<std::size_t>(cfg.dead_pixels));
      EXPECT_EQ(s.dead_pixel_high.size(), s.dead_pixels.size());
    }
}

/// Extremum (by polarity) of `im` within `r` px of (x, y): its position.
std::pair<int, int> extremum(const HostImage& im, double x, double y, int r, Polarity pol) {
  const int cx = static_cast<int>(std::lround(x)), cy = static_cast<int>(std::lround(y));
  int bx = -1, by = -1;
  double best = 0;
  for (int yy = std::max(0, cy - r); yy <= std::min(im.height() - 1, cy + r); ++yy)
    for (int xx = std::max(0, cx - r); xx <= std::min(im.width() - 1, cx + r); ++xx) {
      const double v = pol == Polarity::bright ? px(im, xx, yy) : -px(im, xx, yy);
      if (bx < 0 || v > best) best = v, bx = xx, by = yy;
    }
  return {bx, by};
}

TEST(Synth, RandomTargetsAreWhereTheTruthSays) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(where(seed, "f32 640x480, 5 frames, 12 random targets, clouds off, noise off"));
  SynthConfig c;
  c.width = 640;
  c.height = 480;
  c.type = PixelType::f32;
  c.seed = seed;
  c.frames = 5;
  c.targets = 12;
  c.clouds = 0;  // a smooth sky: the extremum near a target is the target's
  c.noise = 0;
  c.dead_pixels = 0;
  const SynthScene s = synthesize(c);
  ASSERT_EQ(s.targets.size(), 12u);
  for (const SynthTarget& t : s.targets) {
    // Placement promises: inside the margins, above the horizon, SBR in the documented range.
    EXPECT_GE(t.x, 16.0);
    EXPECT_LE(t.x, c.width - 1 - 16.0);
    EXPECT_GE(t.y, 16.0);
    EXPECT_LT(t.y, s.horizon_row(t.x) - 16.0);
    EXPECT_GE(t.sbr, kRandomSbrMin);
    EXPECT_LE(t.sbr, kRandomSbrMax);
  }
  for (const SynthTruth& tr : s.truth) {
    SCOPED_TRACE("frame " + std::to_string(tr.frame) + " target " + std::to_string(tr.id));
    EXPECT_TRUE(tr.visible);  // 640x480 leaves room: every random target stays in the sky
    // The local extremum of the rendered frame: the nearest pixel to a blob's centre
    // (within 1 px), the fuselage of a wing (within 1 px too: 4000 random wings measured
    // 0.73 px at worst, the pixel next to the nearest one).
    const auto [ex, ey] = extremum(s.frames[tr.frame], tr.x, tr.y, 4, tr.polarity);
    const double d = std::hypot(ex - tr.x, ey - tr.y);
    EXPECT_LE(d, 1.0) << (tr.shape == SynthTarget::Shape::blob ? "blob" : "wing") << " at (" << tr.x << ", " << tr.y
                      << "), extremum at (" << ex << ", " << ey << ")";
  }
}

TEST(Synth, TargetSignalAloneOverCloudsAndNoise) {
  // With clouds and noise the frame minus the same scene without targets is the targets'
  // signal alone (the noise stream does not depend on the targets): its extremum is the
  // pixel nearest a blob's centre (<= sqrt(2)/2 px) and peaks at (sbr - 1) b. No dead pixels:
  // they keep clear of the targets, so the scene without targets has them elsewhere (seen:
  // seed 5253104010690220304 put one 4 px from a target in the target-free scene only).
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(where(seed, "f32 400x300, 10 random targets"));
  SynthConfig c;
  c.width = 400;
  c.height = 300;
  c.type = PixelType::f32;
  c.seed = seed;
  c.frames = 2;
  c.targets = 10;
  c.noise = 0.01;
  c.dead_pixels = 0;
  const SynthScene with = synthesize(c);
  c.targets = 0;
  const SynthScene without = synthesize(c);
  for (const SynthTruth& tr : with.truth) {
    HostImage diff(PixelType::f32, c.width, c.height);
    const HostImage &a = with.frames[tr.frame], &b = without.frames[tr.frame];
    for (int y = 0; y < c.height; ++y)
      for (int x = 0; x < c.width; ++x) diff.at<float>(x, y) = a.at<float>(x, y) - b.at<float>(x, y);
    const auto [ex, ey] = extremum(diff, tr.x, tr.y, 4, tr.polarity);
    const bool blob = tr.shape == SynthTarget::Shape::blob;
    EXPECT_LE(std::hypot(ex - tr.x, ey - tr.y), blob ? std::sqrt(0.5) + 1e-9 : 1.0) << "target " << tr.id;
    if (!blob) continue;
    // Peak of a point-sampled Gaussian at distance d from the centre: A exp(-d^2 / 2 sigma^2).
    const double sigma = with.targets[tr.id].sigma, d2 = (ex - tr.x) * (ex - tr.x) + (ey - tr.y) * (ey - tr.y);
    const double expect = (tr.sbr - 1) * tr.background * std::exp(-d2 / (2 * sigma * sigma));
    // Unless noise pushed the pixel out of [0, 1] (then clamping ate some signal), the
    // difference is float rounding of values near 1: a few 1e-7.
    const double va = a.at<float>(ex, ey), vb = b.at<float>(ex, ey);
    if (va > 0 && va < 1 && vb > 0 && vb < 1) {
      EXPECT_NEAR(std::abs(diff.at<float>(ex, ey)), expect, 1e-6) << "target " << tr.id;
    }
  }
}

TEST(Synth, MeasuredSbrOfIsolatedTargetsIsTheRequestedOne) {
  // Measured as SPEC eq. 3 reads it: (b + |peak - b|) / b, with b the mean of a ring 8 to
  // 11 px around the target. u16, no clouds, no noise. Error budget: the sky's vertical
  // gradient is an exponential whose curvature biases the ring mean by about 1e-4 of b at
  // this height (f'' ~ 3e-6 per px^2 times r^2/4 ~ 25 px^2), u16 rounding 1e-5: |measured - requested| <= 2e-3 leaves
  // room for that and no room for a wrong amplitude (the smallest SBR asked for, 1.1, would be off by >= 0.01).
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(where(seed, "u16 480x360, explicit targets on pixel centres"));
  SynthConfig c;
  c.width = 480;
  c.height = 360;
  c.type = PixelType::u16;
  c.seed = seed;
  c.clouds = 0;
  c.noise = 0;
  c.dead_pixels = 0;
  const double sbrs[] = {1.1, 1.2, 1.35, 1.6};
  for (int i = 0; i < 8; ++i) {
    SynthTarget t;
    t.shape = i < 4 ? SynthTarget::Shape::blob : SynthTarget::Shape::wing;
    t.polarity = i % 2 ? Polarity::bright : Polarity::dark;
    t.x = 40 + 55 * i;
    t.y = 60 + 20 * (i % 3);
    t.sigma = t.shape == SynthTarget::Shape::blob ? 0.8 + 0.3 * i : 0.7;
    t.sbr = t.polarity == Polarity::bright ? std::min(sbrs[i % 4], 1.2) : sbrs[i % 4];
    c.target_list.push_back(t);
  }
  const SynthScene s = synthesize(c);
  for (const SynthTarget& t : s.targets) {
    SCOPED_TRACE("target at (" + std::to_string(t.x) + ", " + std::to_string(t.y) + ") sbr " + std::to_string(t.sbr));
    const HostImage& f = s.frames[0];
    double ring = 0;
    int n = 0;
    for (int y = static_cast<int>(t.y) - 12; y <= t.y + 12; ++y)
      for (int x = static_cast<int>(t.x) - 12; x <= t.x + 12; ++x) {
        const double r = std::hypot(x - t.x, y - t.y);
        if (r >= 8 && r <= 11) ring += px(f, x, y), ++n;
      }
    const double b = ring / n;
    const auto [ex, ey] = extremum(f, t.x, t.y, 3, t.polarity);
    const double measured = (b + std::abs(px(f, ex, ey) - b)) / b;
    EXPECT_NEAR(measured, t.sbr, 2e-3);
  }
}

TEST(Synth, K3MeasuresTheRequestedSbrAndSigma) {
  // The same check through K3 (SPEC eq. 3 on the reference fit): noise-free blobs on pixel
  // centres with sigma on the fit's grid. Over a 15 x 15 window the sky is a line plus a
  // curvature of ~1e-4 of b; the line is odd about the centre, so least squares on the
  // even model b + s T ignores it, and the curvature moves SBR by ~1e-4. |error| <= 2e-3.
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(where(seed, "f32 400x300, reference K3"));
  SynthConfig c;
  c.width = 400;
  c.height = 300;
  c.type = PixelType::f32;
  c.seed = seed;
  c.clouds = 0;
  c.noise = 0;
  c.dead_pixels = 0;
  const double sigmas[] = {1.0, 1.5, 2.0};
  const double sbrs[] = {1.12, 1.2, 1.3};
  std::vector<Point> at;
  for (int i = 0; i < 6; ++i) {
    SynthTarget t;
    t.polarity = i % 2 ? Polarity::bright : Polarity::dark;
    t.x = 30 + 60 * i;
    t.y = 40 + 30 * (i % 3);
    t.sigma = sigmas[i % 3];
    t.sbr = sbrs[(i / 2) % 3];
    c.target_list.push_back(t);
    at.push_back(Point{static_cast<int>(t.x), static_cast<int>(t.y)});
  }
  const SynthScene s = synthesize(c);
  Context ctx = Context::open("reference");
  const auto fits = ctx.fit(ctx.upload(s.frames[0]), at);
  ASSERT_EQ(fits.size(), at.size());
  for (std::size_t i = 0; i < at.size(); ++i) {
    const SynthTarget& t = s.targets[i];
    SCOPED_TRACE("target " + std::to_string(i) + " sigma " + std::to_string(t.sigma) + " sbr " + std::to_string(t.sbr));
    EXPECT_EQ(fits[i].descriptor[2], t.sigma);
    EXPECT_EQ(fits[i].descriptor[3], t.sigma);
    EXPECT_NEAR(fits[i].descriptor[4], t.sbr, 2e-3);
    EXPECT_NEAR(fits[i].descriptor[0], s.truth[i].background, 2e-3);
  }
}

TEST(Synth, DeadPixelsWhereTheTruthSaysInEveryFrame) {
  const std::uint64_t seed = test::fresh_seed();
  for (PixelType t : test::kAllTypes) {
    SCOPED_TRACE(where(seed, std::string(to_string(t)) + " 300x200, 4 frames, 40 dead pixels, moving camera"));
    SynthConfig c = busy_config(seed, t, 300, 200);
    c.frames = 4;
    c.dead_pixels = 40;
    const SynthScene s = synthesize(c);
    ASSERT_EQ(s.dead_pixels.size(), 40u);
    std::set<std::pair<int, int>> distinct;
    int high = 0;
    for (std::size_t i = 0; i < s.dead_pixels.size(); ++i) {
      const Point p = s.dead_pixels[i];
      ASSERT_TRUE(p.x >= 0 && p.x < c.width && p.y >= 0 && p.y < c.height);
      distinct.insert({p.x, p.y});
      high += s.dead_pixel_high[i];
      for (const HostImage& f : s.frames) EXPECT_EQ(px(f, p.x, p.y), s.dead_pixel_high[i] ? 1.0 : 0.0);
    }
    EXPECT_EQ(distinct.size(), 40u);
    EXPECT_GT(high, 0);  // both kinds occur (each is a fair coin: P(all one kind) = 2^-39)
    EXPECT_LT(high, 40);
  }
}

TEST(Synth, IntegerCameraShiftMovesTheBackgroundExactly) {
  // Pure translation by whole pixels, noise off: frame k+1 at p + flow equals frame k at p,
  // bit for bit, on sky, clouds and ground (targets and dead pixels off, as they do not
  // move with the background).
  const std::uint64_t seed = test::fresh_seed();
  for (PixelType t : test::kAllTypes) {
    SCOPED_TRACE(where(seed, std::string(to_string(t)) + " 320x240, dx 3, dy -2"));
    SynthConfig c;
    c.width = 320;
    c.height = 240;
    c.type = t;
    c.seed = seed;
    c.frames = 3;
    c.horizon = 0.6;
    c.horizon_tilt = 0.1;
    c.noise = 0;
    c.dead_pixels = 0;
    c.targets = 0;
    c.camera_dx = 3;
    c.camera_dy = -2;
    const SynthScene s = synthesize(c);
    for (int k = 0; k + 1 < c.frames; ++k)
      for (int y = 2; y < c.height; ++y)
        for (int x = 0; x + 3 < c.width; ++x) {
          double u, v;
          s.background_flow(x, y, u, v);
          ASSERT_EQ(u, 3.0);
          ASSERT_EQ(v, -2.0);
          ASSERT_EQ(px(s.frames[k + 1], x + 3, y - 2), px(s.frames[k], x, y))
              << "frame " << k << " (" << x << ", " << y << ")";
        }
    // And the horizon moved with it.
    EXPECT_NEAR(s.horizon_row(100, 1), s.horizon_row(100 - 3) - 2, 1e-9);
  }
}

double bilinear(const HostImage& im, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0, fy = y - y0;
  return (1 - fy) * ((1 - fx) * px(im, x0, y0) + fx * px(im, x0 + 1, y0)) +
         fy * ((1 - fx) * px(im, x0, y0 + 1) + fx * px(im, x0 + 1, y0 + 1));
}

TEST(Synth, BackgroundFlowExplainsSubPixelShiftAndRotation) {
  // A sub-pixel shift plus rotation: warping frame k+1 back along background_flow must
  // reproduce frame k up to bilinear interpolation error (h^2/8 |f''|: the finest cloud and
  // ground octaves have 12 and 2 px cells, so on the sky it is well under 1e-3, on the ground
  // texture larger). Checked against two controls that a wrong flow would not beat: the
  // error with the true flow must be below a quarter of the error with no flow and below a
  // quarter of the error with the flow off by half a pixel along both axes (off along x
  // alone, a sky whose clouds came out faint is the vertical gradient, blind to x: seed
  // 4040559415378552842 read 1.25e-6 against 1.48e-6 and failed the aarch64 run).
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(where(seed, "f32 320x240, dx 1.37, dy 0.61, rotation 0.004"));
  SynthConfig c;
  c.width = 320;
  c.height = 240;
  c.type = PixelType::f32;
  c.seed = seed;
  c.frames = 3;
  c.clouds = 1.0;
  c.noise = 0;
  c.dead_pixels = 0;
  c.targets = 0;
  c.camera_dx = 1.37;
  c.camera_dy = 0.61;
  c.camera_rotation = 0.004;
  const SynthScene s = synthesize(c);
  // Sky only (clouds at full cover): the ground's finest texture is near the sampling limit,
  // where bilinear interpolation says little about the flow. Frames 0 -> 1 and 1 -> 2 (the
  // same field: the camera's pose composes).
  for (int k = 0; k + 1 < c.frames; ++k) {
    double err = 0, err_zero = 0, err_off = 0;
    int n = 0;
    for (int y = 8; y < c.height - 8; ++y)
      for (int x = 8; x < c.width - 8; ++x) {
        if (s.horizon_row(x, k) - y < 8) continue;
        double u, v;
        s.background_flow(x, y, u, v);
        const double ref = px(s.frames[k], x, y);
        err += std::abs(bilinear(s.frames[k + 1], x + u, y + v) - ref);
        err_zero += std::abs(px(s.frames[k + 1], x, y) - ref);
        err_off += std::abs(bilinear(s.frames[k + 1], x + u + 0.5, y + v + 0.5) - ref);
        ++n;
      }
    err /= n, err_zero /= n, err_off /= n;
    std::printf("frame %d -> %d, mean |error| on the sky: true flow %.2e, no flow %.2e, flow + (0.5, 0.5) px %.2e\n", k,
                k + 1, err, err_zero, err_off);
    EXPECT_LT(err, 0.25 * err_zero);
    EXPECT_LT(err, 0.25 * err_off);
    EXPECT_LT(err, 2e-4);  // measured about 3e-5
  }
  // The flow is the similarity transform about the centre: check one point by hand.
  double u, v;
  s.background_flow(0, 0, u, v);
  const double cx = 159.5, cy = 119.5, r = 0.004;
  EXPECT_NEAR(u, std::cos(r) * -cx - std::sin(r) * -cy + cx + 1.37, 1e-12);
  EXPECT_NEAR(v, std::sin(r) * -cx + std::cos(r) * -cy + cy + 0.61, 1e-12);
}

TEST(Synth, HorizonMaskAndVisibility) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(where(seed, "u8 200x150, tilted horizon, rotating camera"));
  SynthConfig c;
  c.width = 200;
  c.height = 150;
  c.seed = seed;
  c.frames = 4;
  c.horizon = 0.6;
  c.horizon_tilt = -0.2;
  c.camera_rotation = 0.02;
  c.camera_dy = 1;
  SynthTarget sky, ground, leaving;
  sky.x = 100, sky.y = 20;
  ground.x = 100, ground.y = 140;
  leaving.x = 195, leaving.y = 30, leaving.vx = 3;  // leaves the frame after frame 1
  c.target_list = {sky, ground, leaving};
  const SynthScene s = synthesize(c);
  for (int k = 0; k < c.frames; ++k) {
    const HostImage m = s.sky_mask(k);
    for (int x = 0; x < c.width; ++x) {
      const double h = s.horizon_row(x, k);
      for (int y = 0; y < c.height; ++y) {
        if (std::abs(y - h) < 1e-6) continue;  // on the line itself rounding decides
        ASSERT_EQ(m.at<std::uint8_t>(x, y), y < h ? 255 : 0) << "frame " << k << " (" << x << ", " << y << ")";
        ASSERT_EQ(s.is_ground(x, y, k), y >= h);
      }
    }
    const SynthTruth* t = &s.truth[static_cast<std::size_t>(k) * 3];
    EXPECT_TRUE(t[0].visible);
    EXPECT_FALSE(t[1].above_horizon);
    EXPECT_FALSE(t[1].visible);
    EXPECT_TRUE(t[1].in_frame);
    EXPECT_EQ(t[2].in_frame, k <= 1) << "frame " << k;
    EXPECT_EQ(t[2].x, 195 + 3 * k);
  }
}

TEST(Synth, TruthJson) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(where(seed, "u8 160x120, 3 frames"));
  const SynthScene s = synthesize(busy_config(seed, PixelType::u8, 160, 120));
  const auto dir = std::filesystem::temp_directory_path() / ("daa_synth_truth_" + std::to_string(seed));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "truth.json").string();
  write_truth_json(path, s, {"a.png", "b.png", "c.png"});
  std::ifstream in(path);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["config"]["width"], 160);
  EXPECT_EQ(j["config"]["seed"], seed);
  EXPECT_EQ(j["config"]["type"], "u8");
  EXPECT_EQ(j["camera"]["dx"], 1.5);
  EXPECT_EQ(j["background_flow"]["r"], 0.001);
  ASSERT_EQ(j["targets"].size(), s.targets.size());
  ASSERT_EQ(j["frames"].size(), 3u);
  EXPECT_EQ(j["frames"][2]["file"], "c.png");
  for (int k = 0; k < 3; ++k)
    for (std::size_t i = 0; i < s.targets.size(); ++i) {
      const auto& t = j["frames"][k]["targets"][i];
      const SynthTruth& tr = s.truth[k * s.targets.size() + i];
      EXPECT_EQ(t["x"].get<double>(), tr.x);
      EXPECT_EQ(t["visible"].get<bool>(), tr.visible);
      EXPECT_EQ(t["polarity"], to_string(tr.polarity));
    }
  ASSERT_EQ(j["dead_pixels"].size(), s.dead_pixels.size());
  EXPECT_EQ(j["dead_pixels"][0]["x"], s.dead_pixels[0].x);
  EXPECT_EQ(j["dead_pixels"][0]["stuck"], s.dead_pixel_high[0] ? "high" : "low");
  // Nothing but the file itself is left in the folder (no temporary).
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir), std::filesystem::directory_iterator()), 1);
  std::filesystem::remove_all(dir);
  try {
    write_truth_json((dir / "no" / "such" / "truth.json").string(), s);
    ADD_FAILURE() << "writing into a missing folder succeeded";
  } catch (const Error& e) {
    EXPECT_EQ(e.category(), ErrorCategory::io);
  }
}

TEST(Synth, BadConfigsNameTheField) {
  struct Case {
    const char* needle;
    SynthConfig config;
  };
  std::vector<Case> cases;
  auto add = [&](const char* needle, auto change) {
    SynthConfig c;
    c.width = 64;
    c.height = 48;
    change(c);
    cases.push_back({needle, c});
  };
  add("config.width = 0", [](SynthConfig& c) { c.width = 0; });
  add("config.height = -3", [](SynthConfig& c) { c.height = -3; });
  add("config.width x config.height = 40000 x 25000", [](SynthConfig& c) { c.width = 40000, c.height = 25000; });
  add("config.frames = 0", [](SynthConfig& c) { c.frames = 0; });
  add("config.noise = -0.1", [](SynthConfig& c) { c.noise = -0.1; });
  add("config.noise = nan", [](SynthConfig& c) { c.noise = std::nan(""); });
  add("config.clouds = 2", [](SynthConfig& c) { c.clouds = 2; });
  add("config.dead_pixels = 5000", [](SynthConfig& c) { c.dead_pixels = 5000; });  // 64x48 has 3072 pixels
  add("config.type = 9", [](SynthConfig& c) { c.type = static_cast<PixelType>(9); });
  add("config.camera_rotation = 1", [](SynthConfig& c) { c.camera_rotation = 1; });
  add("config.target_list[1].sbr = 0.5", [](SynthConfig& c) {
    c.target_list.resize(2);
    c.target_list[1].sbr = 0.5;
  });
  add("config.target_list[0].sigma = 0", [](SynthConfig& c) {
    c.target_list.resize(1);
    c.target_list[0].sigma = 0;
  });
  for (const Case& k : cases) {
    SCOPED_TRACE(k.needle);
    try {
      synthesize(k.config);
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_EQ(e.category(), ErrorCategory::invalid_argument);
      EXPECT_NE(std::string(e.what()).find(k.needle), std::string::npos) << e.what();
      const std::string m = e.what();  // and it states the allowed range
      EXPECT_TRUE(m.find("outside [") != std::string::npos || m.find("more than") != std::string::npos ||
                  m.find("(u8, u16, f32)") != std::string::npos)
          << m;
    }
  }
  // Too many frames for memory: synthesize() refuses, plan_synth() does not.
  SynthConfig big;
  big.width = 4096;
  big.height = 4096;
  big.frames = 300;
  EXPECT_THROW(synthesize(big), Error);
  EXPECT_NO_THROW(plan_synth(big));
  EXPECT_THROW(plan_synth(big).render_frame(300), Error);
}

TEST(Synth, SixteenMegapixelFrame) {
  // The largest frame, clouds and noise on: every target's own signal (the frame minus the
  // same scene without targets, which shares the background and the noise) peaks within
  // 1.5 px of the truth (u8 rounding can tie two pixels) at about (sbr - 1) b.
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(where(seed, "u8 4096x4096"));
  SynthConfig c;
  c.width = 4096;
  c.height = 4096;
  c.seed = seed;
  const SynthScene s = plan_synth(c);
  const HostImage f = s.render_frame(0);
  ASSERT_EQ(f.width(), 4096);
  ASSERT_EQ(f.height(), 4096);
  c.targets = 0;
  const HostImage bare = plan_synth(c).render_frame(0);
  ASSERT_EQ(s.truth.size(), 6u);
  for (const SynthTruth& tr : s.truth) {
    const int x0 = static_cast<int>(tr.x) - 6, y0 = static_cast<int>(tr.y) - 6;
    HostImage diff(PixelType::f32, 13, 13);
    for (int y = 0; y < 13; ++y)
      for (int x = 0; x < 13; ++x)
        diff.at<float>(x, y) = static_cast<float>(px(f, x0 + x, y0 + y) - px(bare, x0 + x, y0 + y));
    const auto [ex, ey] = extremum(diff, tr.x - x0, tr.y - y0, 4, tr.polarity);
    EXPECT_LE(std::hypot(ex + x0 - tr.x, ey + y0 - tr.y), 1.5) << "target " << tr.id;
    // Peak >= half of (sbr - 1) b: sub-pixel placement loses at most exp(-0.25 / sigma^2)
    // of a blob (sigma >= 0.8: 0.68), nothing of a wing (normalised to its peak pixel).
    EXPECT_GT(std::abs(diff.at<float>(ex, ey)), 0.5 * (tr.sbr - 1) * tr.background) << "target " << tr.id;
  }
}

}  // namespace
}  // namespace daa
