// SPDX-License-Identifier: MIT
// Propagation delays, the one place where geometry (microphone positions, array frame) and physics (speed of
// sound, sample rate) meet. delay_model: near field (spherical wave), the delay from any point to each microphone,
// d_m(p) = |p - m_m| * fs / c, in samples; noexcept and allocation-free, for the per-frame code (the peak
// refinement's energy_at, the suppression of a found source, the time-domain beamformer's advances).
// tdoa_table: tau_ij(p) = d_i(p) - d_j(p) for every grid point and microphone pair, built once at construction.
// Pairs are (i, j) with i < j in the order of mic_pairs().
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/geometry.hpp"

namespace earshot {

/// All pairs (i, j), i < j, ordered (0,1), (0,2), ..., (1,2), ...
std::vector<std::pair<int, int>> mic_pairs(int num_mics);

class delay_model {
 public:
  static constexpr std::size_t max_mics = 64;
  /// Microphone positions in the array frame (m); throws std::invalid_argument beyond max_mics.
  delay_model(std::vector<vec3> mics, double speed_of_sound_m_s, double sample_rate_hz);
  /// The array of s (settings::mics_array_frame()), propagation.speed_of_sound and the sample rate.
  explicit delay_model(const settings& s);

  std::size_t num_mics() const noexcept { return mics_.size(); }
  const std::vector<vec3>& mics() const noexcept { return mics_; }
  double samples_per_m() const noexcept { return samples_per_m_; }
  /// Delay from `point` (array frame, m) to microphone m, in samples.
  double delay(vec3 point, std::size_t m) const noexcept { return norm(point - mics_[m]) * samples_per_m_; }
  /// The delays to every microphone, into d[num_mics()] (at most max_mics).
  void delays(vec3 point, double* d) const noexcept {
    for (std::size_t m = 0; m < mics_.size(); ++m) d[m] = delay(point, m);
  }
  /// Largest |tau| any point in space can produce: max over pairs of |m_i - m_j| fs / c, in samples.
  double physical_max() const noexcept;

 private:
  std::vector<vec3> mics_;
  double samples_per_m_;
};

class tdoa_table {
 public:
  tdoa_table(const sphere_grid& grid, const delay_model& model);
  tdoa_table(const sphere_grid& grid, const std::vector<vec3>& mics, double speed_of_sound_m_s, double sample_rate_hz);
  std::size_t num_points() const noexcept { return num_points_; }
  std::size_t num_pairs() const noexcept { return pairs_.size(); }
  const std::vector<std::pair<int, int>>& pairs() const noexcept { return pairs_; }
  /// The propagation the table was built from (for delays between grid points).
  const delay_model& model() const noexcept { return model_; }
  /// The grid the table was built for (a copy: the table does not depend on the caller's).
  const sphere_grid& grid() const noexcept { return grid_; }
  /// tau for point p and pair q, in samples.
  float at(std::size_t p, std::size_t q) const noexcept { return tau_[p * pairs_.size() + q]; }
  /// Largest |tau| over the table, in samples.
  double max_abs() const noexcept { return max_abs_; }
  /// Largest |tau| any point in space can produce for this array (delay_model::physical_max()), in samples.
  double physical_max() const noexcept { return physical_max_; }

 private:
  sphere_grid grid_;
  delay_model model_;
  std::size_t num_points_;
  std::vector<std::pair<int, int>> pairs_;
  std::vector<float> tau_;
  double max_abs_ = 0, physical_max_ = 0;
};

}  // namespace earshot
