// SPDX-License-Identifier: MIT
#include "assignment.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace earshot::eval::detail {
namespace {

struct search {
  const std::vector<std::vector<double>>& cost;
  std::size_t num_cols;
  double unassigned;
  std::vector<int> current, best;
  std::vector<char> used;
  double best_cost = std::numeric_limits<double>::infinity();

  void run(std::size_t row, double so_far) {
    if (so_far >= best_cost) return;
    if (row == cost.size()) {
      best_cost = so_far;
      best = current;
      return;
    }
    for (std::size_t c = 0; c < num_cols; ++c) {
      const double v = cost[row][c];
      if (used[c] || !std::isfinite(v)) continue;
      used[c] = 1;
      current[row] = static_cast<int>(c);
      run(row + 1, so_far + v);
      used[c] = 0;
    }
    current[row] = -1;
    run(row + 1, so_far + unassigned);
  }
};

}  // namespace

std::vector<int> best_assignment(const std::vector<std::vector<double>>& cost, std::size_t num_cols,
                                 double unassigned) {
  search s{cost,
           num_cols,
           unassigned,
           std::vector<int>(cost.size(), -1),
           std::vector<int>(cost.size(), -1),
           std::vector<char>(num_cols, 0)};
  s.run(0, 0.0);
  return s.best;
}

double ospa(const std::vector<std::vector<double>>& d, std::size_t size_x, std::size_t size_y, double cutoff,
            double order) {
  const std::size_t n = std::max(size_x, size_y), m = std::min(size_x, size_y);
  if (n == 0) return 0.0;
  const double cp = std::pow(cutoff, order);
  // Rows: the smaller set. A row left out costs c^p, the same as a pair at or beyond the cutoff.
  const bool x_rows = size_x <= size_y;
  std::vector<std::vector<double>> cost(m, std::vector<double>(n, 0.0));
  for (std::size_t r = 0; r < m; ++r)
    for (std::size_t c = 0; c < n; ++c) {
      const double v = x_rows ? d[r][c] : d[c][r];
      cost[r][c] = std::pow(std::min(v, cutoff), order);
    }
  const std::vector<int> a = best_assignment(cost, n, cp);
  double total = cp * static_cast<double>(n - m);
  for (std::size_t r = 0; r < m; ++r) total += a[r] < 0 ? cp : cost[r][static_cast<std::size_t>(a[r])];
  return std::pow(total / static_cast<double>(n), 1.0 / order);
}

}  // namespace earshot::eval::detail
