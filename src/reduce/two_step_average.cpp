// SPDX-License-Identifier: MIT
#include "earshot/reduce/two_step_average.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace earshot {

two_step_average::two_step_average(const settings& s, const sphere_grid& grid)
    : grid_(grid),
      n_(s.average_frames),
      l_(std::min<int>(s.average_points, static_cast<int>(grid.num_points()))),
      history_(static_cast<std::size_t>(n_) * grid.num_points(), 0.0f),
      sum_(grid.num_points(), 0.0),
      order_(grid.num_points()) {}

void two_step_average::process(const energy_map& map, bool& has_estimate, vec3& estimate) noexcept {
  const std::size_t points = grid_.num_points();
  float* slot = history_.data() + static_cast<std::size_t>(next_) * points;
  for (std::size_t p = 0; p < points; ++p) {
    sum_[p] += static_cast<double>(map.values[p]) - slot[p];
    slot[p] = map.values[p];
  }
  next_ = (next_ + 1) % n_;
  if (next_ == 0) {
    // Once per window, recompute the running sum exactly so float/double round-off cannot drift.
    std::fill(sum_.begin(), sum_.end(), 0.0);
    for (int f = 0; f < n_; ++f)
      for (std::size_t p = 0; p < points; ++p) sum_[p] += history_[static_cast<std::size_t>(f) * points + p];
  }
  seen_ = std::min(seen_ + 1, n_);
  has_estimate = seen_ >= n_;
  if (!has_estimate) return;
  // The l best points and the first one left out: one pass keeping a small sorted list (l is small), far
  // cheaper than sorting all points.
  const std::size_t cap = std::min(points, static_cast<std::size_t>(l_) + 1);
  std::size_t kept = 0;
  for (std::size_t p = 0; p < points; ++p) {
    const double v = sum_[p];
    if (kept == cap && v <= sum_[order_[kept - 1]]) continue;
    std::size_t i = kept < cap ? kept++ : kept - 1;
    while (i > 0 && sum_[order_[i - 1]] < v) {
      order_[i] = order_[i - 1];
      --i;
    }
    order_[i] = static_cast<std::uint32_t>(p);
  }
  // Energy weights above the first point left out: eq. (4) dropped the constant K, and the weights should not
  // depend on it (with K kept, the l weights would be nearly equal and the mean drift towards the centre).
  const double base = kept > static_cast<std::size_t>(l_) ? sum_[order_[static_cast<std::size_t>(l_)]] : 0.0;
  kept = std::min(kept, static_cast<std::size_t>(l_));
  double total = 0;
  vec3 acc{};
  for (std::size_t i = 0; i < kept; ++i) {
    const double w = std::max((sum_[order_[i]] - base) / n_, 0.0);
    acc = acc + w * grid_.points()[order_[i]];
    total += w;
  }
  if (total > 0) {
    estimate = (1.0 / total) * acc;
  } else {
    acc = {};
    for (std::size_t i = 0; i < kept; ++i) acc = acc + grid_.points()[order_[i]];
    estimate = (1.0 / static_cast<double>(kept)) * acc;
  }
}

}  // namespace earshot
