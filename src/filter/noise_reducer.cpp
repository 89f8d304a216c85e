// SPDX-License-Identifier: MIT
#include "earshot/filter/noise_reducer.hpp"

#include <algorithm>
#include <cmath>

namespace earshot {

namespace {

// At one frame per hop (50 ms by default); time constants are expressed in seconds and converted.
constexpr double smoothing_s = 0.07;       // power smoothing before the minimum search
constexpr double smoothing_hz = 70.0;      // and across frequency: a triangle of this half-width
constexpr double presence_s = 0.12;        // smoothing of the speech-presence indicator
constexpr double noise_s = 0.6;            // noise averaging when no speech is present
constexpr double minimum_window_s = 1.5;   // the minimum is searched over 1.5-3 s (two sub-windows)
constexpr float presence_ratio = 6.0f;     // S / S_min above this: speech present (MCRA's delta)
constexpr float noise_only_presence = 0.1f;  // a bin is noise (for cross-spectrum learning) with presence below
constexpr float noise_only_ratio = 2.0f;     // this and its smoothed power below this times lambda_n
constexpr float xi_min = 0.003f;           // -25 dB: the smallest a-priori SNR; every bin keeps a small vote
constexpr float decision_directed = 0.7f;  // share of the previous frame in the a-priori SNR

float coefficient(double tau_s, double hop_s) { return static_cast<float>(std::exp(-hop_s / tau_s)); }

}  // namespace

noise_reducer::noise_reducer(const settings& s, int first_bin, int last_bin)
    : first_(first_bin),
      last_(last_bin),
      window_frames_(std::max(4, static_cast<int>(std::lround(minimum_window_s * 1000.0 / s.hop_ms)))) {
  const auto n = static_cast<std::size_t>(std::max(0, last_ - first_ + 1));
  smoothed_.assign(n, 0.0f);
  minimum_.assign(n, 0.0f);
  running_min_.assign(n, 0.0f);
  presence_.assign(n, 0.0f);
  noise_.assign(n, 0.0f);
  reverb_.assign(n, 0.0f);
  excess_.assign(n, 0.0f);
  clean_.assign(n, 0.0f);
  power_.assign(n, 0.0f);
  smoothed_f_.assign(n, 0.0f);
  const double bin_hz = s.sample_rate_hz / s.frame_samples;
  half_width_ = static_cast<int>(std::lround(smoothing_hz / bin_hz));
  hop_s_ = s.hop_ms / 1000.0;
  // A diffuse field decays by 60 dB per RT60: by 10^(-6 hop / RT60) in power over one hop.
  reverb_on_ = s.reverb_rt60_s > 0.0;
  reverb_decay_ = reverb_on_ ? static_cast<float>(std::pow(10.0, -6.0 * hop_s_ / s.reverb_rt60_s)) : 0.0f;
}

void noise_reducer::process(spectra& inout) noexcept {
  const float a_s = coefficient(smoothing_s, hop_s_), a_p = coefficient(presence_s, hop_s_),
              a_d = coefficient(noise_s, hop_s_);
  const int channels = inout.num_channels;
  const bool first = frames_ == 0;
  const bool reset = ++since_reset_ >= window_frames_;
  if (reset) since_reset_ = 0;
  float* weight = inout.weight.data();
  float* presence = inout.presence.data();
  const auto bins = static_cast<std::size_t>(last_ - first_ + 1);
  for (std::size_t i = 0; i < bins; ++i) {
    float p = 0.0f;
    for (int c = 0; c < channels; ++c) p += std::norm(inout.channel(c)[first_ + static_cast<int>(i)]);
    power_[i] = std::max(p / static_cast<float>(channels), 1e-30f);
  }
  // The power smoothed across frequency (a triangle of half_width_ bins, cut at the band's edges): the minimum
  // search and the presence decision then see a steady noise with far less spread (MCRA smooths in frequency too).
  const int h = half_width_;
  for (std::size_t i = 0; i < bins; ++i) {
    float acc = 0.0f, total = 0.0f;
    const auto lo = static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, static_cast<std::ptrdiff_t>(i) - h));
    const std::size_t hi = std::min(bins - 1, i + static_cast<std::size_t>(h));
    for (std::size_t j = lo; j <= hi; ++j) {
      const auto wj = static_cast<float>(h + 1 - std::abs(static_cast<int>(j) - static_cast<int>(i)));
      acc += wj * power_[j];
      total += wj;
    }
    smoothed_f_[i] = acc / total;
  }
  for (int k = first_; k <= last_; ++k) {
    const auto i = static_cast<std::size_t>(k - first_);
    const float p = power_[i], pf = smoothed_f_[i];
    // This frame is weighed against the noise estimated from the frames before it (MCRA's estimate is for the
    // next frame): at an onset the update below already takes in part of the onset.
    const float noise = first ? p : noise_[i];
    if (first) {
      smoothed_[i] = minimum_[i] = running_min_[i] = pf;
      noise_[i] = p;
    } else {
      smoothed_[i] = a_s * smoothed_[i] + (1.0f - a_s) * pf;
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
    // The reverberant tail and the precedence of the direct sound: what the frames before held above the
    // stationary noise, decaying by the room's gamma per hop and normalised so that a sound held steady counts as
    // all tail. A room's reverberation holds most of a sustained sound's power beyond about 1 m (critical distance
    // about 0.8 m in a 90 m^3 office at RT60 0.5 s), and the frames overlap: only what a bin gains over its own
    // recent past is taken as direct sound (docs/decisions.md, "The chain" step 2, says what this was measured on).
    if (reverb_on_) reverb_[i] = reverb_decay_ * reverb_[i] + (1.0f - reverb_decay_) * excess_[i];
    // Decision-directed a-priori SNR (Ephraim & Malah): the previous frame's clean-power estimate and this
    // frame's excess over the noise. Taking most of it from the previous frame keeps the weight of a noise-only
    // bin independent of this frame's periodogram, whose excess over its mean is what the noise subtraction
    // leaves behind: a weight that grows with it would turn that zero-mean residual into a vote for the noise.
    const float total = std::max(noise + reverb_[i], 1e-30f);
    const float xi = std::max(
        decision_directed * clean_[i] / total + (1.0f - decision_directed) * std::max(p / total - 1.0f, 0.0f), xi_min);
    const float w = xi / (1.0f + xi);
    weight[k] = w;
    clean_[i] = w * w * p;
    // Whether the bin holds more than stationary noise, for learning the noise's cross-spectra: a strict, hard
    // decision. MCRA's lambda_n follows a sound that its presence test misses (weak word ends, reverberant tails,
    // a talker's fricatives: measured up to 7 times the noise floor in a two-talker scene), and a soft weight there
    // teaches the cross-spectrum average the talkers' own correlation, which is then subtracted from them. So a
    // bin is noise only where MCRA's presence is below 0.1 and its frequency-smoothed power below 2 lambda_n (the
    // smoothed power, not this bin's: a steady noise passes nearly always, with little bias from the test).
    presence[k] = presence_[i] < noise_only_presence && pf < noise_only_ratio * noise ? 0.0f : 1.0f;
    excess_[i] = std::max(p - noise, 0.0f);
  }
  ++frames_;
}

}  // namespace earshot
