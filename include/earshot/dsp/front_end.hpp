// SPDX-License-Identifier: MIT
// The spectral front end and the filter stage (paper sections 3.2 and 3.3).
// - stft: Hann window and FFT of every channel of one frame (num_channels x frame_samples -> num_channels x
//   (frame_samples/2 + 1) bins). FFTW plan made once.
// - band_filter: the band-pass stage: per-bin gains, 1 inside [band_low_hz, band_high_hz] with short raised-cosine
//   edges, 0 outside, then (filter.noise_reduction: on) the noise_reducer's per-bin SNR weights and
//   speech-presence probabilities. Both are applied by the beamformer after its weighting (see core/blocks.hpp
//   spectra); stft::process resets them to 1 every frame.
// Both process() calls are noexcept, allocation-free and real-time safe.
#pragma once

#include <memory>

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/dsp/fft.hpp"
#include "earshot/dsp/noise_reducer.hpp"

namespace earshot {

/// Bins [first, last] that the band covers for a frame of n samples (never DC or Nyquist).
struct bin_range {
  int first = 1, last = 1;
  int count() const noexcept { return last - first + 1; }
};
bin_range band_bins(double low_hz, double high_hz, int frame_samples, double sample_rate_hz) noexcept;

class stft {
 public:
  stft(int num_channels, int frame_samples);
  void process(const audio_frame& in, spectra& out) noexcept;

 private:
  int num_channels_, frame_samples_;
  std::unique_ptr<float[]> window_;
  real_fft fft_;
};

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
