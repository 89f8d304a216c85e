// SPDX-License-Identifier: MIT
// Whether a frame holds a sound source at all: the peak energy is compared with the level that uncorrelated
// noise alone would reach (energy_map::noise_sigma, a CFAR-like test that needs no calibration) and with an
// adaptive floor: the minimum of that ratio over the last floor_window_s seconds (minimum statistics), so that a
// sound that never stops (a fan, steady background) stops counting as a source. The result type,
// activity_result, is in core/blocks.hpp. process() is noexcept and allocation-free.
#pragma once

#include <vector>

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

class activity_detector {
 public:
  explicit activity_detector(const settings& s);
  void process(float peak_energy, float noise_sigma, activity_result& out) noexcept;

 private:
  double threshold_, ratio_;
  int sub_len_, num_sub_;
  std::vector<float> sub_min_;
  int sub_pos_ = 0, sub_count_ = 0, filled_ = 0;
  float current_min_;
};

}  // namespace earshot
