// The cascade's scale pyramid (CascadeParams::scales): targets from 2 to 60 px wide each give
// one detection, on the level where they fit K1's window, at their centre in frame pixels;
// one level is the cascade without a pyramid; the horizon mask holds on every level.
#include <cmath>
#include <random>

#include "backends/reference/pyramid_flow.h"
#include "daa/detect.h"
#include "host/src/detect/cascade_levels.h"
#include "host/src/detect/detect_util.h"
#include "tests/harness.h"

namespace daa {
namespace {

struct Blob {
  double x, y, sigma, amplitude;  // amplitude in grey levels, signed
};

// Sky at 128 with Gaussian noise, the blobs added; rows from `ground` on at 40 (0: no ground).
HostImage render(int width, int height, const std::vector<Blob>& blobs, std::mt19937_64& rng, int ground = 0) {
  std::normal_distribution<double> noise(0.0, 1.5);
  HostImage img(PixelType::u8, width, height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      double v = (ground && y >= ground ? 40.0 : 128.0) + noise(rng);
      for (const Blob& b : blobs) {
        const double d2 = (x - b.x) * (x - b.x) + (y - b.y) * (y - b.y);
        if (d2 < 40 * b.sigma * b.sigma) v += b.amplitude * std::exp(-d2 / (2 * b.sigma * b.sigma));
      }
      img.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
  return img;
}

// A level on which a blob of `sigma` frame pixels fits K1's 5-px window: about 1-2 px there.
int expected_level(double sigma) { return std::max(0, static_cast<int>(std::floor(std::log2(sigma / 1.1)))); }

TEST(DetectScales, EachTargetOnceOnTheLevelItFits) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed, "641x479 u8"));
  DAA_OPEN_OR_SKIP(ctx, "reference");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  // Five blobs 1-13 px sigma (2-60 px across), one per column of the frame, random polarity.
  std::vector<Blob> blobs;
  const double sigmas[] = {1.0, 2.4, 4.5, 8.0, 13.0};
  for (int i = 0; i < 5; ++i)
    blobs.push_back({64.0 + 128 * i + 20 * (u(rng) - 0.5), 140 + 200 * u(rng), sigmas[i] * (0.9 + 0.2 * u(rng)),
                     (u(rng) < 0.5 ? -1 : 1) * (50 + 30 * u(rng))});
  const HostImage frame = render(641, 479, blobs, rng);
  CascadeParams p;
  p.use_horizon = false;
  p.scales = 5;
  CascadeDetector det(ctx, CascadeModel{}, p);
  const FrameDetections f = det.process(frame);
  ASSERT_EQ(det.last_stage1().candidates.size(), f.detections.size());
  for (const Blob& b : blobs) {
    SCOPED_TRACE("blob at (" + std::to_string(b.x) + ", " + std::to_string(b.y) + ") sigma " + std::to_string(b.sigma));
    // Within 2 sigma of the centre: exactly one strong detection of the blob's polarity. (Noise
    // gives candidates just above K2's threshold, 0.02, on every level, and their fits may
    // find the blob; the blobs' own responses are 0.1-0.3.)
    const DetectionKind kind = b.amplitude > 0 ? DetectionKind::bright : DetectionKind::dark;
    int on = 0;
    for (std::size_t i = 0; i < f.detections.size(); ++i) {
      const Detection& d = f.detections[i];
      if (d.kind != kind || d.response < 0.05 || std::hypot(d.x - b.x, d.y - b.y) > 2 * b.sigma + 2) continue;
      ++on;
      const double scale = std::ldexp(1.0, d.level);
      EXPECT_LE(std::hypot(d.x - b.x, d.y - b.y), scale + 1.0) << "level " << d.level;
      EXPECT_LE(std::abs(d.level - expected_level(b.sigma)), 1) << "level " << d.level;
      // The box spans the blob: the fit's widths mapped to frame pixels.
      EXPECT_GT(d.box.w, 1.5 * b.sigma) << "level " << d.level;
      EXPECT_LT(d.box.w, 8.0 * b.sigma + 3 * scale) << "level " << d.level;
      // last_stage1() is in frame pixels too.
      const Candidate& c = det.last_stage1().candidates[i];
      EXPECT_LE(std::hypot(c.x - d.x, c.y - d.y), (7 * std::sqrt(2.0) + 1) * scale) << "level " << d.level;
    }
    EXPECT_EQ(on, 1);
  }
}

TEST(DetectScales, OneLevelIsTheCascadeWithoutAPyramid) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed, "333x211 u8"));
  DAA_OPEN_OR_SKIP(ctx, "reference");
  std::mt19937_64 rng(seed);
  const HostImage frame = render(333, 211, {{100, 80, 1.2, 60}, {250, 120, 6.0, -60}}, rng);
  CascadeParams one;
  one.use_horizon = false;
  one.scales = 1;
  CascadeDetector det(ctx, CascadeModel{}, one);
  const FrameDetections f = det.process(frame);
  // The same candidates as the frame pipeline itself, in its order, all on level 0.
  PipelineConfig cfg;
  cfg.width = frame.width();
  cfg.height = frame.height();
  cfg.select = one.select;
  FramePipeline pipe = ctx.make_pipeline(cfg);
  const FrameResult r = pipe.run(frame);
  ASSERT_EQ(f.detections.size(), r.candidates.size());
  for (std::size_t i = 0; i < r.candidates.size(); ++i) {
    EXPECT_EQ(f.detections[i].level, 0);
    EXPECT_EQ(f.detections[i].response, r.candidates[i].response) << i;
    EXPECT_EQ(det.last_stage1().candidates[i], r.candidates[i]) << i;
  }
  // More levels add the large blob's own level and keep the small blob on level 0.
  CascadeParams five = one;
  five.scales = 5;
  CascadeDetector det5(ctx, CascadeModel{}, five);
  bool small = false, large = false;
  for (const Detection& d : det5.process(frame).detections) {
    small = small || (std::hypot(d.x - 100, d.y - 80) < 2 && d.level == 0);
    large = large || (std::hypot(d.x - 250, d.y - 120) < 5 && d.level >= 2 && d.kind == DetectionKind::dark);
  }
  EXPECT_TRUE(small);
  EXPECT_TRUE(large);
}

TEST(DetectScales, HorizonMaskOnEveryLevel) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed, "500x400 u8"));
  DAA_OPEN_OR_SKIP(ctx, "reference");
  std::mt19937_64 rng(seed);
  // Ground from row 260; large and small blobs on it (never searched), one large in the sky.
  const HostImage frame = render(500, 400, {{120, 330, 8.0, 80}, {300, 320, 1.5, 80}, {380, 100, 8.0, 60}}, rng, 260);
  CascadeParams p;
  p.scales = 5;
  CascadeDetector det(ctx, CascadeModel{}, p);
  const FrameDetections f = det.process(frame);
  ASSERT_TRUE(det.horizon().found);
  bool sky = false;
  for (std::size_t i = 0; i < f.detections.size(); ++i) {
    // The candidate's pixel (the fit's centre may lie up to r px away): above the horizon,
    // to within one pixel of its level.
    const Detection& d = f.detections[i];
    const Candidate& c = det.last_stage1().candidates[i];
    EXPECT_LT(c.y, det.horizon().row(c.x) + std::ldexp(1.0, d.level))
        << "at (" << c.x << ", " << c.y << ") level " << d.level;
    sky = sky || std::hypot(d.x - 380, d.y - 100) < 5;
  }
  EXPECT_TRUE(sky);
}

TEST(DetectScales, ReductionIsSpecK5Step3) {
  // The cascade's fused host reduction against the reference's float64 SPEC K5 steps 2-3
  // (blur sigma 1, then the 2x2 mean), from a u8 frame and then from its f32 level, on
  // degenerate and odd sizes. f32 accumulation of 28 terms of at most 1: under 2e-6.
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> grey(0, 255);
  const std::vector<double> g = reference::pyramid::gaussian_weights(1.0);
  for (const auto& [w, h] :
       std::vector<std::pair<int, int>>{{1, 1}, {1, 9}, {9, 1}, {2, 2}, {7, 5}, {33, 17}, {64, 48}}) {
    HostImage frame(PixelType::u8, w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) frame.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(grey(rng));
    reference::Field want = reference::pyramid::intensities(frame.view());
    cv::Mat got = detail::reduce_level(detail::mat_view(frame.view()), 1.0 / 255);
    for (int level = 1; level <= 2; ++level) {
      want = reference::pyramid::reduce(reference::pyramid::blur(want, g));
      ASSERT_EQ(got.cols, want.width) << w << "x" << h << " level " << level;
      ASSERT_EQ(got.rows, want.height) << w << "x" << h << " level " << level;
      double worst = 0;
      for (int y = 0; y < want.height; ++y)
        for (int x = 0; x < want.width; ++x)
          worst = std::max(worst, std::abs(static_cast<double>(got.at<float>(y, x)) - want.at(x, y)));
      EXPECT_LE(worst, 2e-6) << w << "x" << h << " level " << level;
      if (level == 1) got = detail::reduce_level(got);
    }
  }
}

TEST(DetectScales, ScalesOutsideTheRangeAreAnError) {
  DAA_OPEN_OR_SKIP(ctx, "reference");
  for (const int bad : {0, -1, 9}) {
    CascadeParams p;
    p.scales = bad;
    try {
      CascadeDetector det(ctx, CascadeModel{}, p);
      ADD_FAILURE() << "scales = " << bad << ": no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("CascadeParams::scales = " + std::to_string(bad)), std::string::npos)
          << e.what();
      EXPECT_NE(std::string(e.what()).find("[1, 8]"), std::string::npos) << e.what();
    }
  }
  // A frame too small for the levels asked for runs on the levels it has (SPEC K5's count).
  CascadeParams p;
  p.scales = 8;
  p.use_horizon = false;
  CascadeDetector det(ctx, CascadeModel{}, p);
  const HostImage tiny(PixelType::u8, 40, 20);
  EXPECT_NO_THROW(det.process(tiny));
}

}  // namespace
}  // namespace daa
