// SPDX-License-Identifier: MIT
// A streaming IIR band-pass for multichannel audio in the time domain: a 4th-order Butterworth high-pass at
// low_hz followed by a 4th-order Butterworth low-pass at high_hz (each two biquads of dsp/biquad.hpp, bilinear
// transform with pre-warped corners, so the response is -3 dB at each corner and falls at 24 dB/octave outside the band).
// low_hz <= 0 leaves out the high-pass; high_hz at or above 0.49 * sample rate leaves out the low-pass.
// State is kept per channel in double precision, so blocks of any size can follow each other: the output does not
// depend on how the input was cut. Used by JACK's filtered pass-through (capture/jack_source.hpp).
// process() is noexcept, allocation-free and real-time safe.
#pragma once

#include <cstddef>
#include <vector>

#include "earshot/dsp/biquad.hpp"

namespace earshot {

class iir_bandpass {
 public:
  /// Throws std::invalid_argument for a band that is empty or a rate or channel count <= 0.
  iir_bandpass(double low_hz, double high_hz, double sample_rate_hz, int num_channels);

  /// Filters n samples of one channel; in and out may be the same buffer.
  void process(int channel, const float* in, float* out, std::size_t n) noexcept;
  /// Clears the state of every channel (as after construction).
  void reset() noexcept;

  /// The magnitude of the designed response at freq_hz (1 = 0 dB), for tests and docs.
  double magnitude_at(double freq_hz) const noexcept;
  int num_channels() const noexcept { return num_channels_; }
  std::size_t num_sections() const noexcept { return sections_.size(); }

 private:
  std::vector<biquad_coefficients> sections_;
  std::vector<double> state_;  // per channel, per section: s1, s2 (transposed direct form II)
  int num_channels_;
  double sample_rate_hz_;
};

}  // namespace earshot
