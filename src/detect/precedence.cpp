// SPDX-License-Identifier: MIT
#include "earshot/detect/precedence.hpp"

#include <algorithm>
#include <cmath>

namespace earshot {

namespace {
constexpr double rise_db = 10.0;  // an onset: this much above the larger of the two frames before
constexpr double hold_s = 0.25;   // the longest hold (issue 14 item 2: the 0.25 s after an onset)
}  // namespace

precedence_hold::precedence_hold(const settings& s)
    : rise_ratio_(std::pow(10.0, rise_db / 10.0)),
      hold_frames_(std::max(1, static_cast<int>(std::lround(hold_s * 1000.0 / s.hop_ms)))) {}

double precedence_hold::frame_energy(const spectra& x) noexcept {
  // Four partial sums (bins k mod 4), so that the adds do not wait on each other: the total differs from one
  // running sum in its last bits only, and it is compared with its neighbours' by a ratio (process below).
  double e[4] = {0.0, 0.0, 0.0, 0.0};
  for (int c = 0; c < x.num_channels; ++c) {
    const cfloat* b = x.channel(c);
    const float* g = x.gain(c);
    int k = 0;
    for (; k + 4 <= x.num_bins; k += 4)
      for (int j = 0; j < 4; ++j) e[j] += static_cast<double>(g[k + j]) * g[k + j] * std::norm(b[k + j]);
    for (; k < x.num_bins; ++k) e[0] += static_cast<double>(g[k]) * g[k] * std::norm(b[k]);
  }
  return (e[0] + e[1]) + (e[2] + e[3]);
}

bool precedence_hold::process(double energy, bool active, vec3& position, int& grid_index) noexcept {
  const double before = std::max(prev_[0], prev_[1]);
  const double last = prev_[0];
  prev_[1] = prev_[0];
  prev_[0] = energy;
  if (!(energy >= 0.0) || !std::isfinite(energy)) {
    holding_ = false;
    return false;
  }
  const bool onset = active && before > 0.0 && energy > rise_ratio_ * before;
  if (onset) {  // a new hold, at this frame's own position (reported as it is)
    holding_ = true;
    held_for_ = 0;
    held_energy_ = energy;
    position_ = position;
    grid_index_ = grid_index;
    return false;
  }
  if (!holding_) return false;
  if (active && energy > held_energy_) {  // still rising: the direct sound is better centred in this window
    held_energy_ = energy;
    position_ = position;
    grid_index_ = grid_index;
    ++held_for_;
    return false;
  }
  ++held_for_;
  if (held_for_ > hold_frames_ || !(energy < last)) {  // hold_s over, or the sound goes on or another began
    holding_ = false;
    return false;
  }
  position = position_;
  grid_index = grid_index_;
  return true;
}

}  // namespace earshot
