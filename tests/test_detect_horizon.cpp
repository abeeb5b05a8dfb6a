// Horizon estimator: the fitted line matches the planted sky/ground boundary (tilted or
// level, with clouds), no horizon is reported in an all-sky frame, and the mask is the line;
// the skyline follows ground that rises above the line (a hill), and a rolling skyline that
// no line fits once a last horizon exists.
#include <cmath>
#include <functional>

#include "daa/detect.h"
#include "tests/harness.h"

namespace daa {
namespace {

// A sky (gradient + bright cloud ellipses, kept above 0.9 top(x)) over a textured ground
// from row top(x) down.
HostImage sky_over(int w, int h, const std::function<double(int)>& top, bool ground, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.004 * 255);
  struct Cloud {
    double x, y, a, b;
  };
  std::vector<Cloud> clouds;
  double highest = h;
  for (int x = 0; x < w; ++x) highest = std::min(highest, top(x));
  for (int i = 0; i < 6; ++i) clouds.push_back({u(rng) * w, u(rng) * highest * 0.9, 20 + 60 * u(rng), 5 + 15 * u(rng)});
  // Ground texture: random fields, piecewise constant in 24 x 8 cells.
  const int cw = 24, ch = 8;
  std::vector<double> field((w / cw + 2) * (h / ch + 2));
  for (double& f : field) f = 0.2 + 0.26 * u(rng);
  HostImage img(PixelType::u8, w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double v;
      if (ground && y >= top(x)) {
        v = field[(y / ch) * (w / cw + 2) + x / cw];
      } else {
        v = 0.55 + 0.25 * y / h;
        for (const Cloud& c : clouds) {
          const double d = ((x - c.x) / c.a) * ((x - c.x) / c.a) + ((y - c.y) / c.b) * ((y - c.y) / c.b);
          if (d < 1) v = std::max(v, 0.9 - 0.1 * d);
        }
      }
      img.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::clamp(v * 255 + noise(rng), 0.0, 255.0));
    }
  return img;
}

// ...below the line y = h0 + tilt x.
HostImage sky_ground(int w, int h, double h0, double tilt, bool ground, std::mt19937_64& rng) {
  return sky_over(
      w, h, [&](int x) { return h0 + tilt * x; }, ground, rng);
}

// The line within about two rows of the estimator's copy of the truth everywhere (it works
// on ~256 rows and picks the sharpest step of a 2 x H/32-row band test), and the mask is it.
void check_level_and_tilted(int w, int h, PixelType type, std::mt19937_64& rng) {
  // Rows of the frame per row of the estimator's copy: area-resized to 256 up to 512 rows,
  // floor(h / 256)-pixel blocks above.
  const double per_row = h <= 512 ? std::max(1.0, h / 256.0) : static_cast<double>(h / 256);
  const double tolerance = std::max(4.0, 2.2 * per_row);
  for (const auto& [top, tilt] : std::vector<std::pair<double, double>>{{0.75, 0.0}, {0.625, 0.1}, {0.875, -0.12}}) {
    const double h0 = top * h;
    SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h) + " " + to_string(type) + " h0 " + std::to_string(h0) +
                 " tilt " + std::to_string(tilt));
    HostImage img = sky_ground(w, h, h0, tilt, true, rng);
    if (type != PixelType::u8) {  // the same scene in another pixel type
      HostImage other(type, w, h);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const double v = img.at<std::uint8_t>(x, y) / 255.0;
          if (type == PixelType::u16)
            other.at<std::uint16_t>(x, y) = static_cast<std::uint16_t>(std::lround(v * 65535));
          else
            other.at<float>(x, y) = static_cast<float>(v);
        }
      img = std::move(other);
    }
    const Horizon hz = estimate_horizon(img);
    ASSERT_TRUE(hz.found);
    for (int x : {0, w / 4, w / 2, 3 * w / 4, w - 1})
      EXPECT_NEAR(hz.row(x), h0 + tilt * x, tolerance) << "column " << x;
    const HostImage mask = horizon_mask(hz, w, h, 3);
    for (int x : {5, w / 2 + 1, w - 6}) {
      const int r = static_cast<int>(std::ceil(hz.row(x) - 3));
      EXPECT_EQ(mask.at<std::uint8_t>(x, std::max(0, r - 2)), 255);
      EXPECT_EQ(mask.at<std::uint8_t>(x, std::min(h - 1, r + 1)), 0);
    }
  }
}

TEST(DetectHorizon, FindsLevelAndTiltedHorizons) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  check_level_and_tilted(640, 480, PixelType::u8, rng);
}

// Frames taller than 512 rows are reduced in blocks read straight from their pixels (every
// pixel type; odd sizes cut the last blocks), up to 16 MP.
TEST(DetectHorizon, FindsHorizonsInTallFrames) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  check_level_and_tilted(1001, 777, PixelType::u8, rng);
  check_level_and_tilted(1283, 1029, PixelType::u16, rng);
  check_level_and_tilted(999, 1537, PixelType::f32, rng);
  check_level_and_tilted(4608, 3456, PixelType::u8, rng);
}

// The mask is its definition: 255 where y < row(x) - margin, for lines, skylines (NaN strips
// included) and rolling skylines, at odd sizes, every pixel.
TEST(DetectHorizon, MaskIsTheDefinition) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 24; ++trial) {
    const int w = 1 + static_cast<int>(300 * u(rng)), h = 1 + static_cast<int>(200 * u(rng));
    const int margin = static_cast<int>(8 * u(rng));
    Horizon hz;
    hz.found = trial % 6 != 0;
    hz.intercept = h * (1.4 * u(rng) - 0.2);
    hz.slope = 2 * u(rng) - 1;
    hz.line_fits = trial % 3 != 0;
    if (trial % 2 == 0) {
      hz.skyline.resize(1 + static_cast<int>(20 * u(rng)));
      for (double& r : hz.skyline) r = u(rng) < 0.3 ? std::nan("") : h * (1.2 * u(rng) - 0.1);
      hz.skyline_width = w;
    }
    SCOPED_TRACE("trial " + std::to_string(trial) + ": " + std::to_string(w) + "x" + std::to_string(h) + " margin " +
                 std::to_string(margin));
    const HostImage mask = horizon_mask(hz, w, h, margin);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        ASSERT_EQ(mask.at<std::uint8_t>(x, y), (!hz.found || y < hz.row(x) - margin) ? 255 : 0)
            << "at (" << x << ", " << y << "), row(x) " << hz.row(x);
  }
}

TEST(DetectHorizon, NoHorizonInAnAllSkyFrame) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  const HostImage img = sky_ground(640, 480, 480, 0, false, rng);
  const Horizon hz = estimate_horizon(img);
  EXPECT_FALSE(hz.found) << "line at " << hz.intercept << " + " << hz.slope << " x";
  const HostImage mask = horizon_mask(hz, 64, 48);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) ASSERT_EQ(mask.at<std::uint8_t>(x, y), 255);
}

// A hill over a fifth of the width, 40-60 rows above a level horizon: ground from the hill's
// top in its strips (the skyline), the line elsewhere; with skyline_rise 0, the line alone.
TEST(DetectHorizon, SkylineFollowsAHillAboveTheLine) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double h0 = 380, rise = 40 + 20 * u(rng), left = 64 + 384 * u(rng), right = left + 128;
  auto top = [&](int x) { return x >= left && x < right ? h0 - rise : h0; };
  const HostImage img = sky_over(640, 480, top, true, rng);
  HorizonParams skyline;
  skyline.skyline_rise = 0.15;
  const Horizon hz = estimate_horizon(img, skyline);
  ASSERT_TRUE(hz.found);
  EXPECT_TRUE(hz.line_fits);
  for (int x = 0; x < 640; x += 5) {
    // A strip that holds the hill's edge steps somewhere between; 20 px = one strip.
    if (std::abs(x - left) < 20 || std::abs(x - right) < 20) continue;
    EXPECT_NEAR(hz.row(x), top(x), 4.0) << "column " << x << " (hill " << left << "-" << right << ", " << rise
                                        << " rows)";
  }
  HorizonParams line_only;
  line_only.skyline_rise = 0;
  const Horizon flat = estimate_horizon(img, line_only);
  ASSERT_TRUE(flat.found);
  EXPECT_TRUE(flat.skyline.empty());
  EXPECT_NEAR(flat.row((left + right) / 2), h0, 4.0);
}

// A rolling skyline (a sine of amplitude 30 rows: no straight line within the inlier
// distance holds half the strips) is no horizon in a first frame, and is the horizon, strip
// by strip, once the sequence has a last one near it.
TEST(DetectHorizon, RollingSkylineAfterALastHorizon) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double h0 = 360 + 40 * u(rng), phase = 2 * M_PI * u(rng);
  auto top = [&](int x) { return h0 + 30 * std::sin(phase + 2 * M_PI * x / 320.0); };
  const HostImage img = sky_over(640, 480, top, true, rng);
  HorizonParams skyline;
  skyline.skyline_rise = 0.15;
  EXPECT_FALSE(estimate_horizon(img, skyline).found);
  Horizon last;
  last.found = true;
  last.intercept = h0 + 10 * (u(rng) - 0.5);
  EXPECT_FALSE(estimate_horizon(img, {}, last).found) << "the skyline is off by default";
  const Horizon hz = estimate_horizon(img, skyline, last);
  ASSERT_TRUE(hz.found);
  EXPECT_FALSE(hz.line_fits);
  // At strip centres (20 px strips, 1.9 px per row of the estimator's copy): the steepest
  // part of the sine falls 0.6 rows per column, 6 rows over half a strip.
  for (int x = 10; x < 640; x += 20) EXPECT_NEAR(hz.row(x), top(x), 8.0) << "column " << x;
  // A last horizon far from every step (a different scene) is no help.
  last.intercept = h0 - 200;
  EXPECT_FALSE(estimate_horizon(img, skyline, last).found);
}

TEST(DetectHorizon, RejectsBadParameters) {
  const HostImage img(PixelType::u8, 64, 64);
  HorizonParams p;
  p.strips = 2;
  EXPECT_THROW(estimate_horizon(img, p), Error);
  p = {};
  for (double rise : {-0.1, 1.5, std::nan("")}) {
    p.skyline_rise = rise;
    EXPECT_THROW(estimate_horizon(img, p), Error) << "skyline_rise " << rise;
  }
  EXPECT_THROW(horizon_mask(Horizon{}, 8, 8, -1), Error);
}

}  // namespace
}  // namespace daa
