// SPDX-License-Identifier: MIT
// Noise reduction in the filter stage (paper section 3.2; issue 6; ref. [6] of the paper, Valin, Michaud and
// Rouat 2007). Per band bin k of every frame (power P(k) = mean over the channels of |X_c(k)|^2):
// - stationary noise: lambda_n(k) by minima-controlled recursive averaging (MCRA, Cohen & Berdugo 2001), with a
//   speech-presence probability p(k): the smoothed indicator S > 6 S_min, S the power smoothed across frequency
//   (a triangle of +-70 Hz, as MCRA's frequency smoothing) and over 70 ms, S_min its minimum over 1.5-3 s;
// - what counts as noise (issue 14 item 1): MCRA alone takes any sound that plays for a second or two without a
//   pause for noise. lambda_n may rise only where the bin is "fixed in place" or back near its floor. Fixed in
//   place: its spatial signature (the phase of X_c X_0* for every channel c against channel 0, averaged over
//   0.15 s) matches the signature learnt from the noise-only frames where that is coherent (|learnt|^2 >= 0.5: a
//   place, not the nearly-0 average of sensor noise or a diffuse field, which any incoherent frame matches), or it has
//   matched its own 1 s average, without a power onset (6 dB over the last 0.5 s), for 5 s. Near its floor: the
//   smoothed power S below 1.5 x a minimum of S that rises at most 4 dB/s (a fan heard again in a talker's pause).
//   Elsewhere lambda_n may fall but not rise, and it never sits below the floor. What is there from the first frame is
//   taken for noise;
// - reverberation and precedence: lambda_r(k) = gamma lambda_r'(k) + (1 - gamma) max(P'(k) - lambda_n'(k), 0),
//   what the frames before held above the stationary noise, decaying as a diffuse field does (60 dB per RT60: per
//   hop h the power falls by gamma = 10^(-6 h / RT60); filter.reverb_rt60_s; 0.5 s: gamma = 0.25 at a 50 ms hop),
//   and normalised so that a sound held steady counts as all reverberation: only what a bin gains over its recent
//   past is taken as direct sound (the precedence effect: onsets carry the direction);
// - the SNR weight w(k) = xi / (1 + xi) with the decision-directed a-priori SNR (Ephraim & Malah; ref. [6])
//   xi = max(0.7 S'(k) / lambda + 0.3 max(P / lambda - 1, 0), xi_min), lambda = lambda_n + lambda_r, S' = w'^2 P'
//   the previous frame's clean power: a Wiener weight against stationary noise plus the reverberant tail.
//   Taking most of xi from the previous frame keeps a noise-only bin's weight independent of this frame's
//   periodogram (measured: with the plain maximum-likelihood xi the weight and the subtraction's residual are
//   correlated and the fan wins again). xi_min = 0.003 (-25 dB) keeps every bin a small vote: soft, not a gate.
// w goes to spectra::weight, and a hard noise-only decision to spectra::presence (0: p < 0.1, the frequency-
// smoothed power below 2 lambda_n, and S near the floor; 1 otherwise: noise_reducer.cpp says why hard); the
// beamformer multiplies each pair's (PHAT-normalised) cross-spectrum by w and learns the stationary noise's
// cross-spectrum per pair where spectra::presence is 0 (filter/noise_cross_spectra.hpp; beam/srp.hpp). In:
// num_channels x num_bins spectra of one frame (one frame per hop). process() is noexcept, allocation-free and
// real-time safe; its cost is O(channels x band bins).
#pragma once

#include <vector>

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

class noise_reducer {
 public:
  noise_reducer(const settings& s, int first_bin, int last_bin);
  void process(spectra& inout) noexcept;
  /// Stationary noise power estimate of bin k (mean over channels of |X|^2), for tests.
  float noise_power(int k) const noexcept { return noise_[static_cast<std::size_t>(k - first_)]; }
  /// Reverberation power estimate of bin k for the frame last processed, for tests.
  float reverb_power(int k) const noexcept { return reverb_[static_cast<std::size_t>(k - first_)]; }
  /// Per-hop power decay of the reverberation estimate (gamma above).
  float reverb_decay() const noexcept { return reverb_decay_; }
  /// Whether bin k may hold noise in the frame last processed (fixed in place, above), for tests.
  bool fixed_in_place(int k) const noexcept { return fixed_[static_cast<std::size_t>(k - first_)] != 0; }

 private:
  void smooth_in_frequency(const std::vector<float>& in, std::vector<float>& out) const noexcept;
  void update_signatures(const spectra& in) noexcept;

  int first_, last_, window_frames_, half_width_ = 0;
  double hop_s_ = 0.05;
  float reverb_decay_ = 0.0f;
  bool reverb_on_ = false;
  int frames_ = 0, since_reset_ = 0, num_channels_ = 0;
  std::vector<float> smoothed_, minimum_, running_min_, presence_, noise_, reverb_, excess_, clean_;
  std::vector<float> power_, smoothed_f_;  // this frame: mean power over the channels, and smoothed in frequency
  std::vector<float>
      floor_;  // a minimum of the smoothed power that rises at most floor_rise_db_per_s (issue 14 item 1)
  // Spatial signatures, (channels - 1) x band bins each, real and imaginary parts apart (so that the loops over the
  // bins vectorise): this frame's unit phase of X_c X_0*, its 0.15 s average, its 1 s average, and the learnt
  // noise's average (over noise-only frames).
  std::vector<float> phase_re_, phase_im_, fast_re_, fast_im_, slow_re_, slow_im_, learnt_re_, learnt_im_;
  std::vector<float> learn_rate_;  // per bin: the rate the learnt signature moves by this frame (0: not at all)
  std::vector<float> learnt_mass_, level_;       // the learnt signature's weight; the 0.5 s power for onsets
  std::vector<float> match_learnt_, match_own_;  // mean |fast - learnt|^2, |fast - slow|^2, then smoothed
  std::vector<float> scratch_;
  std::vector<float> learnt_coherence_;  // mean |learnt|^2 over the pairs: how much the learnt noise is a place
  std::vector<int> steady_frames_, since_onset_;  // frames matching the own average; frames since an onset
  std::vector<unsigned char> fixed_;
};

}  // namespace earshot
