// SPDX-License-Identifier: MIT
#include "earshot/beam/tdoa.hpp"

#include <algorithm>
#include <cmath>

namespace earshot {

std::vector<std::pair<int, int>> mic_pairs(int num_mics) {
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < num_mics; ++i)
    for (int j = i + 1; j < num_mics; ++j) pairs.emplace_back(i, j);
  return pairs;
}

double delay_samples(vec3 point, vec3 mic, double speed_of_sound_m_s, double sample_rate_hz) noexcept {
  return norm(point - mic) / speed_of_sound_m_s * sample_rate_hz;
}

tdoa_table::tdoa_table(const sphere_grid& grid, const std::vector<vec3>& mics, double speed_of_sound_m_s,
                       double sample_rate_hz)
    : num_points_(grid.num_points()), pairs_(mic_pairs(static_cast<int>(mics.size()))) {
  tau_.resize(num_points_ * pairs_.size());
  std::vector<double> d(mics.size());
  for (std::size_t p = 0; p < num_points_; ++p) {
    for (std::size_t m = 0; m < mics.size(); ++m)
      d[m] = delay_samples(grid.points()[p], mics[m], speed_of_sound_m_s, sample_rate_hz);
    for (std::size_t q = 0; q < pairs_.size(); ++q) {
      const double tau = d[static_cast<std::size_t>(pairs_[q].first)] - d[static_cast<std::size_t>(pairs_[q].second)];
      tau_[p * pairs_.size() + q] = static_cast<float>(tau);
      max_abs_ = std::max(max_abs_, std::abs(tau));
    }
  }
  for (const auto& [i, j] : pairs_)
    physical_max_ = std::max(physical_max_, norm(mics[static_cast<std::size_t>(i)] - mics[static_cast<std::size_t>(j)]) /
                                                speed_of_sound_m_s * sample_rate_hz);
}

}  // namespace earshot
