// Minimum-cost rectangular assignment: the Hungarian algorithm in its shortest augmenting
// path form (Jonker-Volgenant style potentials), O(n^2 m) for n <= m after transposition.
// Forbidden pairings (+inf) are replaced by a cost larger than any feasible total, and rows
// that end up on one are reported unassigned.
#include <cmath>
#include <limits>
#include <string>

#include "daa/detect.h"
#include "daa/error.h"

namespace daa {

namespace {

// a: n x m (n <= m), finite. Returns for each row its column.
std::vector<int> hungarian_rows_le_cols(const std::vector<double>& a, int n, int m) {
  const double inf = std::numeric_limits<double>::infinity();
  // 1-based potentials; p[j] = row matched to column j (0: none).
  std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0);
  std::vector<int> p(m + 1, 0), way(m + 1, 0);
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(m + 1, inf);
    std::vector<char> used(m + 1, 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double cur = a[static_cast<std::size_t>(i0 - 1) * m + (j - 1)] - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {  // augment along the path
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> row_to_col(n, -1);
  for (int j = 1; j <= m; ++j)
    if (p[j] != 0) row_to_col[p[j] - 1] = j - 1;
  return row_to_col;
}

}  // namespace

std::vector<int> solve_assignment(const std::vector<double>& cost, int rows, int cols) {
  if (rows < 0 || cols < 0 || cost.size() != static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols))
    throw Error(ErrorCategory::invalid_argument, "solve_assignment: cost has " + std::to_string(cost.size()) +
                                                     " entries, must be rows x cols = " + std::to_string(rows) + " x " +
                                                     std::to_string(cols));
  std::vector<int> result(rows, -1);
  if (rows == 0 || cols == 0) return result;
  // Forbidden entries become `big`, a cost no feasible assignment can reach.
  double span = 0.0;
  for (double c : cost) {
    if (std::isnan(c) || c == -std::numeric_limits<double>::infinity())
      throw Error(ErrorCategory::invalid_argument, "solve_assignment: cost entries must be finite or +inf");
    if (std::isfinite(c)) span = std::max(span, std::abs(c));
  }
  const double big = (span + 1.0) * (static_cast<double>(std::min(rows, cols)) + 1.0) * 2.0;
  const bool transpose = rows > cols;
  const int n = transpose ? cols : rows, m = transpose ? rows : cols;
  std::vector<double> a(static_cast<std::size_t>(n) * m);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const double c = cost[static_cast<std::size_t>(i) * cols + j];
      const std::size_t k = transpose ? static_cast<std::size_t>(j) * m + i : static_cast<std::size_t>(i) * m + j;
      a[k] = std::isfinite(c) ? c : big;
    }
  const std::vector<int> r = hungarian_rows_le_cols(a, n, m);
  for (int k = 0; k < n; ++k) {
    if (r[k] < 0) continue;
    const int i = transpose ? r[k] : k, j = transpose ? k : r[k];
    if (std::isfinite(cost[static_cast<std::size_t>(i) * cols + j])) result[i] = j;
  }
  return result;
}

}  // namespace daa
