// Hungarian assignment against brute force on random matrices (any shape, forbidden pairs).
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>

#include "daa/detect.h"
#include "tests/harness.h"

namespace daa {
namespace {

// The best (most allowed pairings, then least cost) over every partial injective map.
std::pair<int, double> brute_force(const std::vector<double>& c, int rows, int cols) {
  std::pair<int, double> best{-1, 0.0};
  std::vector<bool> used(cols, false);
  std::function<void(int, int, double)> rec = [&](int r, int count, double sum) {
    if (r == rows) {
      if (count > best.first || (count == best.first && sum < best.second - 1e-12)) best = {count, sum};
      return;
    }
    rec(r + 1, count, sum);  // row r unassigned
    for (int j = 0; j < cols; ++j) {
      const double v = c[static_cast<std::size_t>(r) * cols + j];
      if (used[j] || !std::isfinite(v)) continue;
      used[j] = true;
      rec(r + 1, count + 1, sum + v);
      used[j] = false;
    }
  };
  rec(0, 0, 0.0);
  return best;
}

TEST(DetectHungarian, MatchesBruteForceOnRandomMatrices) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> size(0, 6);
  std::uniform_real_distribution<double> value(-10.0, 10.0), unit(0.0, 1.0);
  for (int trial = 0; trial < 400; ++trial) {
    const int rows = size(rng), cols = size(rng);
    const double forbid = trial % 3 == 0 ? 0.0 : unit(rng) * 0.6;
    const bool ties = trial % 5 == 0;
    std::vector<double> c(static_cast<std::size_t>(rows) * cols);
    for (double& v : c) {
      v = ties ? std::round(value(rng) / 5.0) : value(rng);
      if (unit(rng) < forbid) v = std::numeric_limits<double>::infinity();
    }
    SCOPED_TRACE("trial " + std::to_string(trial) + " " + std::to_string(rows) + "x" + std::to_string(cols));
    const std::vector<int> a = solve_assignment(c, rows, cols);
    ASSERT_EQ(a.size(), static_cast<std::size_t>(rows));
    std::vector<bool> used(cols, false);
    int count = 0;
    double sum = 0;
    for (int r = 0; r < rows; ++r) {
      if (a[r] < 0) continue;
      ASSERT_LT(a[r], cols);
      ASSERT_FALSE(used[a[r]]) << "column " << a[r] << " assigned twice";
      used[a[r]] = true;
      const double v = c[static_cast<std::size_t>(r) * cols + a[r]];
      ASSERT_TRUE(std::isfinite(v)) << "forbidden pairing used";
      ++count;
      sum += v;
    }
    const auto best = brute_force(c, rows, cols);
    EXPECT_EQ(count, best.first);
    EXPECT_NEAR(sum, best.second, 1e-9);
  }
}

TEST(DetectHungarian, LargeSquareIsAPermutation) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> value(0.0, 1.0);
  const int n = 200;  // the paper's "usually less than 200" targets
  std::vector<double> c(n * n);
  for (double& v : c) v = value(rng);
  // Plant a cheap permutation: the optimum must find it.
  std::vector<int> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  for (int i = 0; i < n; ++i) c[static_cast<std::size_t>(i) * n + perm[i]] = -1.0;
  const auto a = solve_assignment(c, n, n);
  for (int i = 0; i < n; ++i) EXPECT_EQ(a[i], perm[i]) << "row " << i;
}

TEST(DetectHungarian, RejectsBadInput) {
  EXPECT_THROW(solve_assignment({1.0, 2.0}, 1, 3), Error);
  EXPECT_THROW(solve_assignment({std::nan("")}, 1, 1), Error);
  EXPECT_THROW(solve_assignment({-std::numeric_limits<double>::infinity()}, 1, 1), Error);
  EXPECT_EQ(solve_assignment({}, 0, 4).size(), 0u);
  EXPECT_EQ(solve_assignment({}, 3, 0), std::vector<int>(3, -1));
}

}  // namespace
}  // namespace daa
