// SPDX-License-Identifier: MIT
// Internal to src/eval: the smallest-cost one-to-one assignment of a few rows to columns (exhaustive search with
// pruning; rows and columns are truth sources and tracks, a handful each), and OSPA built on it.
#pragma once

#include <cstddef>
#include <vector>

namespace earshot::eval::detail {

/// cost[r][c] (+infinity: not allowed); a row may also stay unassigned at cost `unassigned`. Returns, per row,
/// its column or -1, minimising the total cost; each column is taken at most once.
std::vector<int> best_assignment(const std::vector<std::vector<double>>& cost, std::size_t num_cols, double unassigned);

/// OSPA (Schuhmacher, Vo, Vo 2008) between two sets given their pairwise distances d[i][j] (|X| x |Y|), with
/// cutoff c and order p: ((1/n)(min over assignments of sum min(d, c)^p + c^p (n - m)))^(1/p), n = max(|X|, |Y|),
/// m = min; 0 when both sets are empty.
double ospa(const std::vector<std::vector<double>>& d, std::size_t size_x, std::size_t size_y, double cutoff,
            double order);

}  // namespace earshot::eval::detail
