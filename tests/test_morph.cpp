// K1: the reference against OpenCV (an independent fact), then every backend against the
// reference, bit-exact for every pixel type.
#include <gtest/gtest.h>

#if !DAA_KERNELS_ONLY  // a kernels-only build (e.g. aarch64 under qemu) has no OpenCV
#include <opencv2/imgproc.hpp>
#endif

#include "backends/reference/reference.h"
#include "harness.h"

namespace daa {
namespace {

#if !DAA_KERNELS_ONLY
int cv_type(PixelType t) { return t == PixelType::u8 ? CV_8U : t == PixelType::u16 ? CV_16U : CV_32F; }

cv::Mat as_mat(const HostImage& img) {
  return cv::Mat(img.height(), img.width(), cv_type(img.type()), const_cast<void*>(img.data())).clone();
}

// SPEC's cross-check: erode/dilate with 1x(2w+1) and (2w+1)x1 kernels on the image padded
// by 2w replicated pixels, then cropped.
void opencv_morph(const HostImage& in, int w, cv::Mat& bright, cv::Mat& dark) {
  cv::Mat src = as_mat(in), padded;
  cv::copyMakeBorder(src, padded, 2 * w, 2 * w, 2 * w, 2 * w, cv::BORDER_REPLICATE);
  const cv::Mat kh = cv::getStructuringElement(cv::MORPH_RECT, {2 * w + 1, 1});
  const cv::Mat kv = cv::getStructuringElement(cv::MORPH_RECT, {1, 2 * w + 1});
  cv::Mat oh, ov, ch, cv_;
  cv::morphologyEx(padded, oh, cv::MORPH_OPEN, kh);
  cv::morphologyEx(padded, ov, cv::MORPH_OPEN, kv);
  cv::morphologyEx(padded, ch, cv::MORPH_CLOSE, kh);
  cv::morphologyEx(padded, cv_, cv::MORPH_CLOSE, kv);
  const cv::Rect inner(2 * w, 2 * w, in.width(), in.height());
  cv::Mat open = cv::max(oh(inner), ov(inner)), close = cv::min(ch(inner), cv_(inner));
  bright = src - open;
  dark = close - src;
}

HostImage from_mat(const cv::Mat& m, PixelType t) {
  HostImage out(t, m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y)
    std::memcpy(out.row<unsigned char>(0) + y * m.cols * pixel_size(t), m.ptr(y), m.cols * pixel_size(t));
  return out;
}
#endif

HostImage reference_map(const HostImage& in, int w, bool bright) {
  HostImage b(in.type(), in.width(), in.height()), d(in.type(), in.width(), in.height());
  reference::morph(in.view(), b.view(), d.view(), w);
  return bright ? b : d;
}

#if !DAA_KERNELS_ONLY
TEST(MorphReference, MatchesOpenCVLineKernels) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (auto [wd, ht] : test::odd_sizes())
      for (int w : {1, 2, 3, 7}) {
        SCOPED_TRACE(test::trace("reference", seed,
                                 std::string(to_string(t)) + " " + std::to_string(wd) + "x" + std::to_string(ht) +
                                     " w=" + std::to_string(w)));
        const HostImage in = (wd * ht) % 2 ? test::random_image(t, wd, ht, rng, 6) : test::random_image(t, wd, ht, rng);
        cv::Mat cb, cd;
        opencv_morph(in, w, cb, cd);
        EXPECT_EQ(test::bit_difference(reference_map(in, w, true), from_mat(cb, t)), "");
        EXPECT_EQ(test::bit_difference(reference_map(in, w, false), from_mat(cd, t)), "");
      }
}

TEST(MorphReference, SixteenMegapixelMatchesOpenCV) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed, "u8 4096x4096"));
  std::mt19937_64 rng(seed);
  const HostImage in = test::spotty_image(PixelType::u8, 4096, 4096, rng);
  cv::Mat cb, cd;
  opencv_morph(in, 2, cb, cd);
  HostImage b(in.type(), in.width(), in.height()), d(in.type(), in.width(), in.height());
  reference::morph(in.view(), b.view(), d.view(), 2);
  EXPECT_EQ(test::bit_difference(b, from_mat(cb, PixelType::u8)), "");
  EXPECT_EQ(test::bit_difference(d, from_mat(cd, PixelType::u8)), "");
}
#endif

TEST(MorphReference, NonNegativeAndFlatGivesZero) {
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  SCOPED_TRACE(test::trace("reference", seed));
  const HostImage in = test::random_image(PixelType::f32, 61, 47, rng);
  for (bool bright : {true, false}) {
    const HostImage m = reference_map(in, 2, bright);
    for (int y = 0; y < m.height(); ++y)
      for (int x = 0; x < m.width(); ++x) ASSERT_GE(m.at<float>(x, y), 0.0f) << x << "," << y;
  }
  HostImage flat(PixelType::u16, 33, 9);
  for (int y = 0; y < 9; ++y)
    for (int x = 0; x < 33; ++x) flat.at<std::uint16_t>(x, y) = 4242;
  EXPECT_EQ(test::bit_difference(reference_map(flat, 3, true), HostImage(PixelType::u16, 33, 9)), "");
  EXPECT_EQ(test::bit_difference(reference_map(flat, 3, false), HostImage(PixelType::u16, 33, 9)), "");
}

// A single bright pixel on a flat background: M+ holds it, M- is zero; the dark case mirrors.
TEST(MorphReference, PointTargets) {
  HostImage in(PixelType::u8, 21, 21);
  for (int y = 0; y < 21; ++y)
    for (int x = 0; x < 21; ++x) in.at<std::uint8_t>(x, y) = 100;
  in.at<std::uint8_t>(10, 10) = 180;
  in.at<std::uint8_t>(3, 15) = 40;
  const HostImage b = reference_map(in, 2, true), d = reference_map(in, 2, false);
  EXPECT_EQ(b.at<std::uint8_t>(10, 10), 80);
  EXPECT_EQ(d.at<std::uint8_t>(3, 15), 60);
  EXPECT_EQ(b.at<std::uint8_t>(3, 15), 0);
  EXPECT_EQ(d.at<std::uint8_t>(10, 10), 0);
}

class MorphBackend : public ::testing::TestWithParam<std::string> {};

TEST_P(MorphBackend, BitExactAgainstReference) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  std::mt19937_64 rng(seed);
  for (PixelType t : test::kAllTypes)
    for (auto [wd, ht] : test::odd_sizes())
      for (int w : {1, 2, 5}) {
        SCOPED_TRACE(test::trace(GetParam(), seed,
                                 std::string(to_string(t)) + " " + std::to_string(wd) + "x" + std::to_string(ht) +
                                     " w=" + std::to_string(w)));
        const HostImage in = test::spotty_image(t, wd, ht, rng);
        const Image dev = ctx.upload(in);
        Image bright = test::poisoned(ctx, t, wd, ht), dark = test::poisoned(ctx, t, wd, ht);
        ctx.morph(dev, bright, dark, MorphParams{w});
        EXPECT_EQ(test::bit_difference(ctx.download(bright), reference_map(in, w, true)), "");
        EXPECT_EQ(test::bit_difference(ctx.download(dark), reference_map(in, w, false)), "");
      }
}

TEST_P(MorphBackend, StridedViewsRoundTrip) {
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace(GetParam(), seed));
  std::mt19937_64 rng(seed);
  const HostImage in = test::random_image(PixelType::u16, 41, 23, rng);
  std::vector<std::uint16_t> strided(50 * 23);
  for (int y = 0; y < 23; ++y)
    for (int x = 0; x < 41; ++x) strided[y * 50 + x] = in.at<std::uint16_t>(x, y);
  const Image dev = ctx.upload(ConstImageView(strided.data(), PixelType::u16, 41, 23, 50));
  const MorphMaps maps = ctx.morph(dev, {});
  EXPECT_EQ(test::bit_difference(ctx.download(maps.bright), reference_map(in, 2, true)), "");
}

TEST_P(MorphBackend, SixteenMegapixelFrame) {
  if (GetParam() == "reference") GTEST_SKIP() << "the reference is checked at 16 MP against OpenCV";
  DAA_OPEN_OR_SKIP(ctx, GetParam());
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace(GetParam(), seed, "u8 4096x4096"));
  std::mt19937_64 rng(seed);
  const HostImage in = test::spotty_image(PixelType::u8, 4096, 4096, rng);
  const MorphMaps maps = ctx.morph(ctx.upload(in), {});
  EXPECT_EQ(test::bit_difference(ctx.download(maps.bright), reference_map(in, 2, true)), "");
  EXPECT_EQ(test::bit_difference(ctx.download(maps.dark), reference_map(in, 2, false)), "");
}

// Every backend, and every K1 variant each declares (harness.h: backends_and_variants).
INSTANTIATE_TEST_SUITE_P(Backends, MorphBackend, ::testing::ValuesIn(test::backends_and_variants("K1")),
                         test::backend_test_name);

}  // namespace
}  // namespace daa
