// SPDX-License-Identifier: MIT
#include "earshot/beam/tdoa.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace earshot {

std::vector<std::pair<int, int>> mic_pairs(int num_mics) {
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < num_mics; ++i)
    for (int j = i + 1; j < num_mics; ++j) pairs.emplace_back(i, j);
  return pairs;
}

delay_model::delay_model(std::vector<vec3> mics, double speed_of_sound_m_s, double sample_rate_hz)
    : mics_(std::move(mics)), samples_per_m_(sample_rate_hz / speed_of_sound_m_s) {
  if (mics_.size() > max_mics) throw std::invalid_argument("more than 64 microphones");
}

delay_model::delay_model(const settings& s)
    : delay_model(s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz) {}

double delay_model::physical_max() const noexcept {
  double out = 0;
  for (std::size_t i = 0; i < mics_.size(); ++i)
    for (std::size_t j = i + 1; j < mics_.size(); ++j) out = std::max(out, norm(mics_[i] - mics_[j]) * samples_per_m_);
  return out;
}

tdoa_table::tdoa_table(const sphere_grid& grid, const delay_model& model)
    : grid_(grid),
      model_(model),
      num_points_(grid.num_points()),
      pairs_(mic_pairs(static_cast<int>(model.num_mics()))),
      physical_max_(model.physical_max()) {
  tau_.resize(num_points_ * pairs_.size());
  std::vector<double> d(model_.num_mics());
  for (std::size_t p = 0; p < num_points_; ++p) {
    model_.delays(grid.points()[p], d.data());
    for (std::size_t q = 0; q < pairs_.size(); ++q) {
      const double tau = d[static_cast<std::size_t>(pairs_[q].first)] - d[static_cast<std::size_t>(pairs_[q].second)];
      tau_[p * pairs_.size() + q] = static_cast<float>(tau);
      max_abs_ = std::max(max_abs_, std::abs(tau));
    }
  }
}

tdoa_table::tdoa_table(const sphere_grid& grid, const std::vector<vec3>& mics, double speed_of_sound_m_s,
                       double sample_rate_hz)
    : tdoa_table(grid, delay_model(mics, speed_of_sound_m_s, sample_rate_hz)) {}

}  // namespace earshot
