// SPDX-License-Identifier: MIT
// The paper's estimate (section 3.4): the mean energy per grid point over the last n frames, then the
// energy-weighted mean position of the l points with the highest mean energy; none until n frames were seen.
// process() is noexcept and allocation-free.
#pragma once

#include <cstdint>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

class two_step_average {
 public:
  two_step_average(const settings& s, const sphere_grid& grid);
  /// Adds a frame's map; sets has_estimate and estimate.
  void process(const energy_map& map, bool& has_estimate, vec3& estimate) noexcept;
  /// The mean energy per point over the frames in the window (valid once n frames were seen).
  const std::vector<double>& mean_sum() const noexcept { return sum_; }

 private:
  const sphere_grid& grid_;
  int n_, l_;
  std::vector<float> history_;  // n x points
  std::vector<double> sum_;
  std::vector<std::uint32_t> order_;
  int next_ = 0, seen_ = 0;
};

}  // namespace earshot
