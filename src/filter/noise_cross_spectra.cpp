// SPDX-License-Identifier: MIT
#include "earshot/filter/noise_cross_spectra.hpp"

#include <algorithm>

namespace earshot {

namespace {

// Time constant of the averages: a fan or an air conditioner holds its cross-spectrum for minutes, a talker or a
// test source that hops stays at one place for a second or less; 2 s averages ~80 frames (estimation noise about
// 11 % of the noise's level per bin) and takes up only ~15-25 % of a source that stays 0.6-1 s in one place while
// the presence detector misses it.
constexpr double noise_cross_s = 2.0;
// While an average fills (its weight below 0.5 s of frames), each frame counts at most 1/(0.5 s of frames): a
// sound present from the first frame is not taken for noise at once, a fan there from the start is learnt in ~1 s.
constexpr double noise_start_s = 0.5;

}  // namespace

noise_cross_spectra::noise_cross_spectra(const settings& s, const std::vector<std::pair<int, int>>& pairs)
    : pairs_(pairs),
      num_channels_(s.num_channels),
      band_(band_bins(s.band_low_hz, s.band_high_hz, s.frame_samples, s.sample_rate_hz)),
      keep_(static_cast<float>(std::exp(-s.hop_ms / 1000.0 / noise_cross_s))),
      min_mass_(static_cast<float>(std::max(1.0, noise_start_s * 1000.0 / s.hop_ms))),
      noise_(pairs_.size() * static_cast<std::size_t>(band_.count()), cfloat(0.0f, 0.0f)),
      power_(static_cast<std::size_t>(num_channels_) * band_.count(), 0.0f),
      mass_(static_cast<std::size_t>(band_.count()), 0.0f),
      rate_(static_cast<std::size_t>(band_.count()), 0.0f) {}

void noise_cross_spectra::begin_frame(const float* presence, const float* magnitude, int stride) noexcept {
  // Weighted by the bins' noise-only probability 1 - p, with exponential forgetting (2 s):
  // rate = (1 - p) / max(total weight so far, 0.5 s of frames).
  const bin_range band = band_;
  for (int k = band.first; k <= band.last; ++k) {
    const auto b = static_cast<std::size_t>(k - band.first);
    const float absent = std::clamp(1.0f - presence[k], 0.0f, 1.0f);
    if (absent > 0.0f) mass_[b] = keep_ * mass_[b] + absent;  // the average ages only as it learns
    rate_[b] = absent / std::max(mass_[b], min_mass_);
  }
  // The noise's own power per channel, averaged the same way: the coherence of its cross-spectra.
  for (int c = 0; c < num_channels_; ++c) {
    const float* m = magnitude + static_cast<std::size_t>(c) * stride;
    float* np = power_.data() + static_cast<std::size_t>(c) * band.count();
    for (int k = band.first; k <= band.last; ++k) {
      const auto b = static_cast<std::size_t>(k - band.first);
      np[b] += rate_[b] * (m[k] * m[k] - np[b]);
    }
  }
}

noise_cross_spectra::pair_estimate noise_cross_spectra::pair(std::size_t q) noexcept {
  const auto bins = static_cast<std::size_t>(band_.count());
  const auto i = static_cast<std::size_t>(pairs_[q].first), j = static_cast<std::size_t>(pairs_[q].second);
  return {noise_.data() + q * bins, power_.data() + i * bins, power_.data() + j * bins, mass_.data(), rate_.data()};
}

cfloat noise_cross_spectra::at(std::size_t q, int k) const noexcept {
  if (k < band_.first || k > band_.last || q >= pairs_.size()) return {0.0f, 0.0f};
  return noise_[q * static_cast<std::size_t>(band_.count()) + static_cast<std::size_t>(k - band_.first)];
}

}  // namespace earshot
