// SPDX-License-Identifier: MIT
#include "earshot/filter/band_pass.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "earshot/dsp/fft.hpp"

namespace earshot {

bin_range band_bins(double low_hz, double high_hz, int frame_samples, double sample_rate_hz) noexcept {
  const double bin_hz = sample_rate_hz / frame_samples;
  bin_range r;
  r.first = std::max(1, static_cast<int>(std::ceil(low_hz / bin_hz)));
  r.last = std::min(frame_samples / 2 - 1, static_cast<int>(std::floor(high_hz / bin_hz)));
  if (r.last < r.first) r.last = r.first;
  return r;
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
      g = from_edge >= ramp ? 1.0f : static_cast<float>(raised_cosine_ramp(from_edge, ramp));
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
