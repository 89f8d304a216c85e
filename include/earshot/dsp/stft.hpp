// SPDX-License-Identifier: MIT
// The short-time Fourier transform of one frame: Hann window and FFT of every channel (num_channels x
// frame_samples -> num_channels x (frame_samples/2 + 1) bins), FFTW plan made once. process() also resets the
// spectra's per-bin gains, weights and presence to 1 (the filter stage sets them). noexcept, allocation-free,
// real-time safe.
#pragma once

#include <memory>

#include "earshot/core/blocks.hpp"
#include "earshot/dsp/fft.hpp"

namespace earshot {

class stft {
 public:
  stft(int num_channels, int frame_samples);
  void process(const audio_frame& in, spectra& out) noexcept;

 private:
  int num_channels_, frame_samples_;
  std::unique_ptr<float[]> window_;
  real_fft fft_;
};

}  // namespace earshot
