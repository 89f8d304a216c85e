// SPDX-License-Identifier: MIT
#include "earshot/dsp/stft.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

namespace earshot {

stft::stft(int num_channels, int frame_samples)
    : num_channels_(num_channels),
      frame_samples_(frame_samples),
      window_(hann_window(static_cast<std::size_t>(frame_samples))),
      fft_(static_cast<std::size_t>(frame_samples), static_cast<std::size_t>(num_channels)) {}

void stft::process(const audio_frame& in, spectra& out) noexcept {
  float* dst = fft_.input();
  for (int c = 0; c < num_channels_; ++c) {
    const float* src = in.channel(c);
    float* d = dst + static_cast<std::size_t>(c) * frame_samples_;
    for (int n = 0; n < frame_samples_; ++n) d[n] = src[n] * window_[static_cast<std::size_t>(n)];
  }
  fft_.execute();
  std::memcpy(out.bins.data(), fft_.output(), sizeof(cfloat) * out.bins.size());
  std::fill(out.gains.begin(), out.gains.end(), 1.0f);
  std::fill(out.weight.begin(), out.weight.end(), 1.0f);
  std::fill(out.presence.begin(), out.presence.end(), 1.0f);
}

}  // namespace earshot
