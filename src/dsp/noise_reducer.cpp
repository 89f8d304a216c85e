// SPDX-License-Identifier: MIT
#include "earshot/dsp/noise_reducer.hpp"

#include <algorithm>
#include <cmath>

namespace earshot {

namespace {

// At one frame per hop (50 ms by default); time constants are expressed in seconds and converted.
constexpr double smoothing_s = 0.07;      // power smoothing before the minimum search
constexpr double presence_s = 0.12;       // smoothing of the speech-presence indicator
constexpr double noise_s = 0.6;           // noise averaging when no speech is present
constexpr double minimum_window_s = 1.5;  // the minimum is searched over 1.5-3 s (two sub-windows)
constexpr float presence_ratio = 5.0f;    // S / S_min above this: speech present (MCRA's delta)
constexpr float decision_directed = 0.9f;
constexpr float gate_snr = 1.0f;          // a-priori SNR (linear) below which a bin's gain is 0

float coefficient(double tau_s, double hop_s) { return static_cast<float>(std::exp(-hop_s / tau_s)); }

}  // namespace

noise_reducer::noise_reducer(const settings& s, int first_bin, int last_bin)
    : first_(first_bin), last_(last_bin),
      window_frames_(std::max(4, static_cast<int>(std::lround(minimum_window_s * 1000.0 / s.hop_ms)))) {
  const auto n = static_cast<std::size_t>(std::max(0, last_ - first_ + 1));
  smoothed_.assign(n, 0.0f);
  minimum_.assign(n, 0.0f);
  running_min_.assign(n, 0.0f);
  presence_.assign(n, 0.0f);
  noise_.assign(n, 0.0f);
  prev_gain2_snr_.assign(n, 0.0f);
  gain_.assign(n, 1.0f);
  hop_s_ = s.hop_ms / 1000.0;
}

void noise_reducer::process(spectra& inout) noexcept {
  const float a_s = coefficient(smoothing_s, hop_s_), a_p = coefficient(presence_s, hop_s_),
              a_d = coefficient(noise_s, hop_s_);
  const int channels = inout.num_channels;
  const bool first = frames_ == 0;
  const bool reset = ++since_reset_ >= window_frames_;
  if (reset) since_reset_ = 0;
  for (int k = first_; k <= last_; ++k) {
    const auto i = static_cast<std::size_t>(k - first_);
    float p = 0.0f;
    for (int c = 0; c < channels; ++c) p += std::norm(inout.channel(c)[k]);
    p /= static_cast<float>(channels);
    p = std::max(p, 1e-30f);
    if (first) {
      smoothed_[i] = minimum_[i] = running_min_[i] = noise_[i] = p;
    } else {
      smoothed_[i] = a_s * smoothed_[i] + (1.0f - a_s) * p;
      minimum_[i] = std::min(minimum_[i], smoothed_[i]);
      running_min_[i] = std::min(running_min_[i], smoothed_[i]);
      if (reset) {
        minimum_[i] = std::min(running_min_[i], smoothed_[i]);
        running_min_[i] = smoothed_[i];
      }
      const float present = smoothed_[i] > presence_ratio * minimum_[i] ? 1.0f : 0.0f;
      presence_[i] = a_p * presence_[i] + (1.0f - a_p) * present;
      const float a = a_d + (1.0f - a_d) * presence_[i];
      noise_[i] = a * noise_[i] + (1.0f - a) * p;
    }
    const float gamma = p / std::max(noise_[i], 1e-30f);
    const float xi = decision_directed * prev_gain2_snr_[i] + (1.0f - decision_directed) * std::max(gamma - 1.0f, 0.0f);
    float g = xi / (1.0f + xi);
    if (xi < gate_snr) g = 0.0f;
    prev_gain2_snr_[i] = g * g * gamma;
    gain_[i] = g;
    for (int c = 0; c < channels; ++c) inout.gain(c)[k] *= g;
  }
  ++frames_;
}

}  // namespace earshot
