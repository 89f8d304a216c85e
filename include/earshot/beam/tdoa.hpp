// SPDX-License-Identifier: MIT
// Time differences of arrival from every grid point to every microphone pair, near field (spherical wave):
// tau_ij(p) = (|p - m_i| - |p - m_j|) / c, in samples. Geometry (grid, array) and physics (speed of sound,
// sample rate) meet here once, at construction. Pairs are (i, j) with i < j in the order of mic_pairs().
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/core/geometry.hpp"

namespace earshot {

/// All pairs (i, j), i < j, ordered (0,1), (0,2), ..., (1,2), ...
std::vector<std::pair<int, int>> mic_pairs(int num_mics);

/// Propagation delay from a point to a microphone, in samples.
double delay_samples(vec3 point, vec3 mic, double speed_of_sound_m_s, double sample_rate_hz) noexcept;

class tdoa_table {
 public:
  tdoa_table(const sphere_grid& grid, const std::vector<vec3>& mics, double speed_of_sound_m_s,
             double sample_rate_hz);
  std::size_t num_points() const noexcept { return num_points_; }
  std::size_t num_pairs() const noexcept { return pairs_.size(); }
  const std::vector<std::pair<int, int>>& pairs() const noexcept { return pairs_; }
  /// tau for point p and pair q, in samples.
  float at(std::size_t p, std::size_t q) const noexcept { return tau_[p * pairs_.size() + q]; }
  /// Largest |tau| over the table, in samples.
  double max_abs() const noexcept { return max_abs_; }
  /// Largest |tau| any point in space can produce for this array: max |m_i - m_j| / c, in samples.
  double physical_max() const noexcept { return physical_max_; }

 private:
  std::size_t num_points_;
  std::vector<std::pair<int, int>> pairs_;
  std::vector<float> tau_;
  double max_abs_ = 0, physical_max_ = 0;
};

}  // namespace earshot
