// K2: the reference against a brute-force reading of SPEC (window argmax under the
// (R, earlier-in-raster-order) key), with many ties and a mask; then every backend.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>

#include "backends/reference/reference.h"
#include "harness.h"

namespace daa {
namespace {

// p is kept iff it wins its window: a larger R wins; on equal R the earlier pixel wins.
std::vector<Candidate> brute_force(const HostImage& R, const HostImage* mask, double T, int q, int n, Polarity pol) {
  auto f = [&](int x, int y) {
    switch (R.type()) {
      case PixelType::u8:
        return R.at<std::uint8_t>(x, y) / 255.0;
      case PixelType::u16:
        return R.at<std::uint16_t>(x, y) / 65535.0;
      default:
        return double(R.at<float>(x, y));
    }
  };
  std::vector<Candidate> out;
  for (int y = 0; y < R.height(); ++y)
    for (int x = 0; x < R.width(); ++x) {
      if (mask && mask->at<std::uint8_t>(x, y) == 0) continue;
      if (!(f(x, y) > T)) continue;
      int bx = x, by = y;
      for (int yy = std::max(0, y - q); yy <= std::min(R.height() - 1, y + q); ++yy)
        for (int xx = std::max(0, x - q); xx <= std::min(R.width() - 1, x + q); ++xx) {
          const bool earlier = yy < by || (yy == by && xx < bx);
          if (f(xx, yy) > f(bx, by) || (f(xx, yy) == f(bx, by) && earlier)) bx = xx, by = yy;
        }
      if (bx == x && by == y) out.push_back({x, y, f(x, y), pol});
    }
  std::stable_sort(out.begin(), out.end(),
                   [](const Candidate& a, const Candidate& b) { return a.response > b.response; });
  if (out.size() > static_cast<std::size_t>(n)) out.resize(n);
  return out;
}

std::vector<Candidate> reference_select(const HostImage& R, const HostImage* mask, const SelectParams& p,
                                        Polarity pol) {
  ConstImageView m;
  if (mask) m = mask->view();
  const auto raw = reference::select(R.view(), mask ? &m : nullptr, detail::make_select_args(R.type(), p));
  std::vector<Candidate> out;
  for (const auto& c : raw) out.push_back({c.x, c.y, c.response / pixel_scale(R.type()), pol});
  return out;
}

HostImage random_mask(int w, int h, std::mt19937_64& rng) {
  HostImage m(PixelType::u8, w, h);
  std::bernoulli_distribution keep(0.8);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<std::uint8_t>(x, y) = keep(rng) ? static_cast<std::uint8_t>(1 + x % 200) : 0;
  return m;
}

TEST(SelectReference, MatchesBruteForceWithTiesAndMask) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (auto [w, h] : test::odd_sizes())
      for (int q : {1, 2, 5})
        for (bool use_mask : {false, true}) {
          SCOPED_TRACE(test::trace("reference", seed,
                                   std::string(to_string(t)) + " " + std::to_string(w) + "x" + std::to_string(h) +
                                       " q=" + std::to_string(q)));
          const HostImage R = test::random_image(t, w, h, rng, 5);  // 5 levels: many ties
          const HostImage mask = random_mask(w, h, rng);
          SelectParams p;
          p.threshold = 0.2;
          p.radius = q;
          p.max_count = 1 << 20;
          const auto expect = brute_force(R, use_mask ? &mask : nullptr, p.threshold, q, p.max_count, Polarity::dark);
          EXPECT_EQ(reference_select(R, use_mask ? &mask : nullptr, p, Polarity::dark), expect);
        }
}

TEST(SelectReference, TopNAndOrder) {
  HostImage R(PixelType::u8, 40, 3);
  for (int x = 0; x < 40; x += 4) R.at<std::uint8_t>(x, 1) = static_cast<std::uint8_t>(x % 12 == 0 ? 200 : 100);
  SelectParams p;
  p.threshold = 0.0;
  p.radius = 1;
  p.max_count = 5;
  const auto c = reference_select(R, nullptr, p, Polarity::bright);
  ASSERT_EQ(c.size(), 5u);
  // R = 200 at x = 0, 12, 24, 36 (raster order), then 100 at x = 4.
  EXPECT_EQ(c[0].x, 0);
  EXPECT_EQ(c[1].x, 12);
  EXPECT_EQ(c[3].x, 36);
  EXPECT_EQ(c[4].x, 4);
  EXPECT_DOUBLE_EQ(c[0].response, 200.0 / 255.0);
}

// The threshold is in f(R) units and the test is strict: f(R) > T exactly as doubles
// compare, even where T * 255 rounds across an integer.
TEST(SelectReference, ThresholdIsExactAndStrict) {
  for (PixelType t : test::kAllTypes)
    for (int k : {1, 100, 129, 254}) {
      const double s = pixel_scale(t);
      const double T = t == PixelType::f32 ? k / 256.0 : k / s;
      HostImage R(t, 5, 1);
      if (t == PixelType::u8) R.at<std::uint8_t>(0, 0) = k, R.at<std::uint8_t>(4, 0) = k + 1;
      if (t == PixelType::u16) R.at<std::uint16_t>(0, 0) = k, R.at<std::uint16_t>(4, 0) = k + 1;
      if (t == PixelType::f32)
        R.at<float>(0, 0) = static_cast<float>(T), R.at<float>(4, 0) = std::nextafter(static_cast<float>(T), 2.0f);
      SelectParams p;
      p.radius = 1;
      p.threshold = T;
      const auto c = reference_select(R, nullptr, p, Polarity::bright);
      ASSERT_EQ(c.size(), 1u) << to_string(t) << " k=" << k;
      EXPECT_EQ(c[0].x, 4) << to_string(t) << " k=" << k;
    }
}

class SelectBackend : public ::testing::TestWithParam<std::string> {};

TEST_P(SelectBackend, IdenticalListsToReference) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (auto [w, h] : test::odd_sizes())
      for (int q : {1, 3, 7}) {
        SCOPED_TRACE(test::trace(
            GetParam(), seed,
            std::string(to_string(t)) + " " + std::to_string(w) + "x" + std::to_string(h) + " q=" + std::to_string(q)));
        const HostImage R = test::random_image(t, w, h, rng, 7);
        const HostImage mask = random_mask(w, h, rng);
        SelectParams p;
        p.threshold = 0.3;
        p.radius = q;
        p.max_count = (w * h) % 3 == 0 ? 5 : 100000;
        const Image dev = ctx.upload(R), dev_mask = ctx.upload(mask);
        EXPECT_EQ(ctx.select(dev, Polarity::bright, p), reference_select(R, nullptr, p, Polarity::bright));
        EXPECT_EQ(ctx.select(dev, Polarity::dark, p, &dev_mask), reference_select(R, &mask, p, Polarity::dark));
      }
}

// T < 0: every pixel passes the threshold, zeros included, so R = 0 pixels are candidates
// where no other pixel of the window beats them (backends that compute an integer map in its
// own type read 0 outside the image and must still find the zero at (0, 0)).
TEST_P(SelectBackend, NegativeThresholdKeepsZeros) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (auto [w, h] : test::odd_sizes())
      for (int q : {1, 3}) {
        SCOPED_TRACE(test::trace(
            GetParam(), seed,
            std::string(to_string(t)) + " " + std::to_string(w) + "x" + std::to_string(h) + " q=" + std::to_string(q)));
        HostImage R = test::random_image(t, w, h, rng, 2);  // two levels: zeros everywhere
        // (0, 0) = 0 with a zero after it: a candidate only by the raster rule.
        auto* bytes = static_cast<std::uint8_t*>(R.data());
        std::memset(bytes, 0, std::min(w, 2) * pixel_size(t));
        if (w == 1 && h > 1) std::memset(bytes + pixel_size(t), 0, pixel_size(t));
        const HostImage mask = random_mask(w, h, rng);
        SelectParams p;
        p.threshold = -0.1;
        p.radius = q;
        p.max_count = 100000;
        const Image dev = ctx.upload(R), dev_mask = ctx.upload(mask);
        EXPECT_EQ(ctx.select(dev, Polarity::bright, p), reference_select(R, nullptr, p, Polarity::bright));
        EXPECT_EQ(ctx.select(dev, Polarity::dark, p, &dev_mask), reference_select(R, &mask, p, Polarity::dark));
      }
}

// A sky-like map: zero but for a few 3x3 plateaus (ties inside each, and between patches)
// above T. Backends that test the window only where a pixel passes T (halide's CPU path,
// opencl's vector reject) take their sparse path here, which the dense random maps above
// do not reach.
HostImage sparse_map(PixelType t, int w, int h, std::mt19937_64& rng) {
  HostImage R(t, w, h);
  std::uniform_int_distribution<int> level(0, 2), count(1, 6);
  const int patches = count(rng);
  for (int i = 0; i < patches; ++i) {
    const int cx = static_cast<int>(rng() % static_cast<std::uint64_t>(w));
    const int cy = static_cast<int>(rng() % static_cast<std::uint64_t>(h));
    for (int y = std::max(0, cy - 1); y <= std::min(h - 1, cy + 1); ++y)
      for (int x = std::max(0, cx - 1); x <= std::min(w - 1, cx + 1); ++x) {
        const int v = 150 + 50 * level(rng);  // f(R) in {0.59, 0.78, 0.98} > T = 0.3
        if (t == PixelType::u8) R.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(v);
        if (t == PixelType::u16) R.at<std::uint16_t>(x, y) = static_cast<std::uint16_t>(v * 257);
        if (t == PixelType::f32) R.at<float>(x, y) = static_cast<float>(v / 255.0);
      }
  }
  return R;
}

TEST_P(SelectBackend, IdenticalListsOnSparseMaps) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  auto sizes = test::odd_sizes();
  sizes.push_back({1031, 67});  // many 64-pixel runs per row, a partial last one
  // q = 256: windows wider than the frame. Halide's GPU targets have no sparse path (their
  // per-pixel test costs O(q) per pixel: minutes for q = 256 on PoCL and lavapipe).
  std::vector<int> radii = {1, 7, 256};
  if (GetParam().rfind("halide-", 0) == 0) radii = {1, 7};
  for (PixelType t : test::kAllTypes)
    for (auto [w, h] : sizes)
      for (int q : radii) {
        SCOPED_TRACE(test::trace(
            GetParam(), seed,
            std::string(to_string(t)) + " " + std::to_string(w) + "x" + std::to_string(h) + " q=" + std::to_string(q)));
        const HostImage R = sparse_map(t, w, h, rng);
        const HostImage mask = random_mask(w, h, rng);
        SelectParams p;
        p.threshold = 0.3;
        p.radius = q;
        p.max_count = 1000;
        const Image dev = ctx.upload(R), dev_mask = ctx.upload(mask);
        EXPECT_EQ(ctx.select(dev, Polarity::bright, p), reference_select(R, nullptr, p, Polarity::bright));
        EXPECT_EQ(ctx.select(dev, Polarity::dark, p, &dev_mask), reference_select(R, &mask, p, Polarity::dark));
      }
}

TEST_P(SelectBackend, SixteenMegapixelMorphMap) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace(GetParam(), seed, "u16 4096x4096"));
  std::mt19937_64 rng(seed);
  const HostImage R = test::random_image(PixelType::u16, 4096, 4096, rng, 300);
  SelectParams p;
  p.threshold = 0.9;
  p.radius = 4;
  p.max_count = 5000;
  EXPECT_EQ(ctx.select(ctx.upload(R), Polarity::bright, p), reference_select(R, nullptr, p, Polarity::bright));
}

INSTANTIATE_TEST_SUITE_P(Backends, SelectBackend, ::testing::ValuesIn(test::all_backends()), test::backend_test_name);

}  // namespace
}  // namespace daa
