// Stage 2: the LUT is monotonic and matches the densities; the SVM model round-trips
// through its files and separates two descriptor classes; bad model files fail clearly.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "daa/detect.h"
#include "tests/harness.h"

namespace daa {
namespace {

TEST(DetectLut, MonotonicAndCloseToTheSmoothedLogOdds) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  // Positives N(1, 1), negatives N(-1, 1): the true log odds is 2x. A kernel density of
  // bandwidth h is the sample convolved with N(0, h^2), so the table estimates the log odds
  // of N(+-1, 1 + h^2), i.e. 2x / (1 + h^2).
  std::normal_distribution<double> p(1.0, 1.0), n(-1.0, 1.0);
  std::vector<double> pos(800), neg(2400);
  for (double& v : pos) v = p(rng);
  for (double& v : neg) v = n(rng);
  const ScoreLut lut = ScoreLut::build(pos, neg);
  const auto& t = lut.table();
  for (std::size_t i = 1; i < t.size(); ++i) ASSERT_GE(t[i], t[i - 1]) << "bin " << i;
  const double h = lut.bandwidth();
  EXPECT_GT(h, 0.0);
  // Sampling wiggles in the tails of the central 99% decide h; for unit-variance classes a
  // bandwidth past 2 would mean the ladder or the monotonicity test is broken.
  EXPECT_LT(h, 2.0);
  // Tolerance: a kernel estimate's relative standard error is sqrt(R(K) / (n h p(x))) with
  // R(K) = 1 / (2 sqrt(pi)) for the Gaussian kernel; the log ratio adds both classes' errors.
  // Four standard errors, plus 0.05 for the table's linear interpolation.
  auto density = [h](double x, double mu) {
    const double v = 1 + h * h;
    return std::exp(-(x - mu) * (x - mu) / (2 * v)) / std::sqrt(2 * M_PI * v);
  };
  for (double x : {-1.0, -0.5, 0.0, 0.5, 1.0}) {
    const double rk = 1 / (2 * std::sqrt(M_PI));
    const double se = std::sqrt(rk / (pos.size() * h * density(x, 1.0)) + rk / (neg.size() * h * density(x, -1.0)));
    EXPECT_NEAR(lut.llr(x), 2.0 * x / (1 + h * h), 4 * se + 0.05) << "x = " << x << " h = " << h;
  }
  EXPECT_EQ(lut.llr(-100.0), t.front());
  EXPECT_EQ(lut.llr(100.0), t.back());

  // Outliers in the wrong tails make the raw ratio non-monotonic: the bandwidth grows until
  // it is monotonic again, and the odds keep their order.
  pos.push_back(-4.5);
  neg.push_back(4.5);
  const ScoreLut wide = ScoreLut::build(pos, neg);
  for (std::size_t i = 1; i < wide.table().size(); ++i) ASSERT_GE(wide.table()[i], wide.table()[i - 1]) << "bin " << i;
  EXPECT_GT(wide.llr(2.0), 0.5);
  EXPECT_LT(wide.llr(-2.0), -0.5);
}

TEST(DetectLut, ReversedClassesStillMonotonic) {
  const ScoreLut lut = ScoreLut::build({-1.0, -1.2, -0.8, -1.1}, {1.0, 1.1, 0.9, 1.3});
  const auto& t = lut.table();
  for (std::size_t i = 1; i < t.size(); ++i) ASSERT_GE(t[i], t[i - 1]);
  EXPECT_THROW(ScoreLut::build({}, {1.0}), Error);
  EXPECT_THROW(ScoreLut::build({std::nan("")}, {1.0}), Error);
}

std::array<double, kDescriptorSize> draw(std::mt19937_64& rng, bool target) {
  std::normal_distribution<double> z(0.0, 1.0);
  std::array<double, kDescriptorSize> d{};
  for (int k = 0; k < kDescriptorSize; ++k) d[k] = z(rng) * (k + 1) * 0.1;
  if (target) {  // targets: a compact, bright, low-residual blob
    d[1] += 0.4;
    d[2] = 1.5 + 0.2 * z(rng);
    d[3] = 1.5 + 0.2 * z(rng);
    d[4] += 0.8;
  } else {
    d[2] = 3.0 + 1.0 * z(rng);
    d[3] = 3.0 + 1.0 * z(rng);
  }
  d[6] = -std::numeric_limits<double>::infinity();  // empty residual sums happen: must be handled
  return d;
}

TEST(DetectSvm, TrainsSeparatesAndRoundTrips) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  std::vector<std::array<double, kDescriptorSize>> d;
  std::vector<bool> y;
  for (int i = 0; i < 240; ++i) {
    const bool t = i % 3 == 0;
    d.push_back(draw(rng, t));
    y.push_back(t);
  }
  const CascadeModel m = CascadeModel::train(d, y, seed);
  ASSERT_TRUE(m.trained());
  // Fresh samples: most targets above 0 LLR, most clutter below.
  int tp = 0, tn = 0;
  std::vector<std::array<double, kDescriptorSize>> fresh;
  for (int i = 0; i < 200; ++i) fresh.push_back(draw(rng, i % 2 == 0));
  for (int i = 0; i < 200; ++i) {
    const double l = m.llr(fresh[i]);
    if (i % 2 == 0)
      tp += l > 0;
    else
      tn += l <= 0;
  }
  EXPECT_GE(tp, 85);
  EXPECT_GE(tn, 85);

  const auto dir = std::filesystem::temp_directory_path() / ("daa_svm_" + std::to_string(seed));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "model.json").string();
  m.save(path);
  ASSERT_TRUE(std::filesystem::exists(dir / "model.svm.yml"));
  const CascadeModel back = CascadeModel::load(path);
  for (const auto& f : fresh) {
    // The SVM file stores float support vectors with 17 significant digits: bit-identical.
    ASSERT_EQ(back.decision(f), m.decision(f));
    ASSERT_EQ(back.llr(f), m.llr(f));
  }
  EXPECT_EQ(back.trained_scales(), 0);  // save() records no stage 1; daa train adds it
  // The stage 1 a model was trained on (stage1.scales, which daa train writes), and a value
  // that is no int refused naming the field.
  {
    nlohmann::json j;
    std::ifstream(path) >> j;
    j["stage1"] = {{"scales", 5}};
    std::ofstream(dir / "scaled.json") << j.dump();
    EXPECT_EQ(CascadeModel::load((dir / "scaled.json").string()).trained_scales(), 5);
    j["stage1"]["scales"] = 5.5e21;
    std::ofstream(dir / "scaled.json") << j.dump();
    try {
      (void)CascadeModel::load((dir / "scaled.json").string());
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("scales = 5.5e+21 is not an int"), std::string::npos) << e.what();
    }
  }
  // Unreadable files: a clear io error naming the file.
  try {
    (void)CascadeModel::load((dir / "missing.json").string());
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.category(), ErrorCategory::io);
    EXPECT_NE(std::string(e.what()).find("missing.json"), std::string::npos) << e.what();
  }
  { std::ofstream(dir / "bad.json") << "{ not json"; }
  EXPECT_THROW((void)CascadeModel::load((dir / "bad.json").string()), Error);
  { std::ofstream(dir / "model.svm.yml") << "%YAML:1.0\nbroken: [\n"; }
  EXPECT_THROW((void)CascadeModel::load(path), Error);
  std::filesystem::remove_all(dir);
}

TEST(DetectSvm, RejectsOneClassTraining) {
  std::vector<std::array<double, kDescriptorSize>> d(10);
  EXPECT_THROW(CascadeModel::train(d, std::vector<bool>(10, true)), Error);
  EXPECT_THROW(CascadeModel::train(d, std::vector<bool>(9, true)), Error);
}

}  // namespace
}  // namespace daa
