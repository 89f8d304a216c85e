// SPDX-License-Identifier: MIT
#include "earshot/dsp/front_end.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

namespace earshot {

bin_range band_bins(double low_hz, double high_hz, int frame_samples, double sample_rate_hz) noexcept {
  const double bin_hz = sample_rate_hz / frame_samples;
  bin_range r;
  r.first = std::max(1, static_cast<int>(std::ceil(low_hz / bin_hz)));
  r.last = std::min(frame_samples / 2 - 1, static_cast<int>(std::floor(high_hz / bin_hz)));
  if (r.last < r.first) r.last = r.first;
  return r;
}

stft::stft(int num_channels, int frame_samples)
    : num_channels_(num_channels), frame_samples_(frame_samples), window_(hann_window(static_cast<std::size_t>(frame_samples))),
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

band_filter::band_filter(const settings& s)
    : band_(band_bins(s.band_low_hz, s.band_high_hz, s.frame_samples, s.sample_rate_hz)),
      gains_(std::make_unique<float[]>(static_cast<std::size_t>(s.frame_samples / 2 + 1))),
      num_bins_(s.frame_samples / 2 + 1) {
  const int ramp = std::clamp(band_.count() / 20, 1, 8);
  for (int k = 0; k < num_bins_; ++k) {
    float g = 0.0f;
    if (k >= band_.first && k <= band_.last) {
      const int from_edge = std::min(k - band_.first, band_.last - k);
      g = from_edge >= ramp ? 1.0f
                            : static_cast<float>(0.5 - 0.5 * std::cos(std::numbers::pi * (from_edge + 1) / (ramp + 1)));
    }
    gains_[static_cast<std::size_t>(k)] = g;
  }
  if (s.noise_reduction) noise_ = std::make_unique<noise_reducer>(s, band_.first, band_.last);
}

void band_filter::process(spectra& inout) noexcept {
  for (int c = 0; c < inout.num_channels; ++c) {
    float* g = inout.gain(c);
    for (int k = 0; k < num_bins_; ++k) g[k] *= gains_[static_cast<std::size_t>(k)];
  }
  if (noise_) noise_->process(inout);
}

}  // namespace earshot
