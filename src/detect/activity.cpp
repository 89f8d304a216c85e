// SPDX-License-Identifier: MIT
#include "earshot/detect/activity.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace earshot {

activity_detector::activity_detector(const settings& s)
    : threshold_(s.activity_threshold_sigma),
      ratio_(s.activity_floor_ratio),
      num_sub_(8),
      sub_min_(8, 0.0f),
      current_min_(std::numeric_limits<float>::infinity()) {
  const double hop_s = s.hop_samples / s.sample_rate_hz;
  sub_len_ = std::max(1, static_cast<int>(std::lround(s.activity_floor_window_s / hop_s / num_sub_)));
}

void activity_detector::process(float peak_energy, float noise_sigma, activity_result& out) noexcept {
  const float snr = noise_sigma > 0.0f && std::isfinite(peak_energy) ? peak_energy / noise_sigma : 0.0f;
  // Minimum statistics: the floor is the minimum over num_sub_ sub-windows; until all have been seen, the time
  // before the input started counts as unknown (floor 0), so a sound present from the start is a source.
  current_min_ = std::min(current_min_, snr);
  if (++sub_count_ >= sub_len_) {
    sub_min_[static_cast<std::size_t>(sub_pos_)] = current_min_;
    sub_pos_ = (sub_pos_ + 1) % num_sub_;
    filled_ = std::min(filled_ + 1, num_sub_);
    sub_count_ = 0;
    current_min_ = std::numeric_limits<float>::infinity();
  }
  float floor = 0.0f;
  if (filled_ == num_sub_) {
    floor = std::min(*std::min_element(sub_min_.begin(), sub_min_.end()), current_min_);
  }
  const double needed = std::max(threshold_, ratio_ * floor);
  out.snr = snr;
  out.floor = floor;
  out.active = snr > needed;
  out.probability = static_cast<float>(1.0 / (1.0 + std::exp(-(snr - needed) / (0.15 * needed))));
}

}  // namespace earshot
