// SPDX-License-Identifier: MIT
// The filter stage (paper section 3.2): band-pass and noise reduction, as per-bin weights of the spectra.
// band_filter sets per-bin gains, 1 inside [band_low_hz, band_high_hz] with short raised-cosine edges, 0
// outside, then (filter.noise_reduction: on) the noise_reducer's per-bin SNR weights and speech-presence
// probabilities. The beamformer applies them after its weighting (core/blocks.hpp spectra). process() is
// noexcept, allocation-free and real-time safe. (JACK's filtered pass-through uses filter/iir_bandpass.hpp.)
#pragma once

#include <memory>

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/filter/noise_reducer.hpp"

namespace earshot {

/// Bins [first, last] that the band covers for a frame of n samples (never DC or Nyquist).
struct bin_range {
  int first = 1, last = 1;
  int count() const noexcept { return last - first + 1; }
};
bin_range band_bins(double low_hz, double high_hz, int frame_samples, double sample_rate_hz) noexcept;

class band_filter {
 public:
  explicit band_filter(const settings& s);
  /// Writes the band gains into out.gains (multiplying what is there) and, with noise reduction, the weights and
  /// presence probabilities into out.weight and out.presence.
  void process(spectra& inout) noexcept;
  bin_range band() const noexcept { return band_; }

 private:
  bin_range band_;
  std::unique_ptr<float[]> gains_;
  int num_bins_;
  std::unique_ptr<noise_reducer> noise_;  ///< when filter.noise_reduction is on
};

}  // namespace earshot
