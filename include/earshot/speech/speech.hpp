// SPDX-License-Identifier: MIT
// Speech probability per tracked source (issue 17 section 1; docs/speech.md): the probability that a track's
// source is a person talking, from the signal steered to it, not from the mixture.
//
// steer_power: delay-and-sum of one frame's spectra toward a point (the near-field delays of beam/tdoa.hpp's
// delay_model), the power of the steered bins. speech_features: per-frame primitives of that power spectrum
// (band energies, harmonic contrast and pitch, spectral flatness and centroid) kept over a short history
// (speech_history_s), and the window's features (pitch strength, pitch movement, 2-8 Hz modulation of the band
// envelopes, spectral flux, onset rate, ...). speech_classifier: a logistic regression over the standardised
// features, with the weights of src/speech/speech_weights.hpp (written by tests/tools/fit_speech.cpp).
// speech_estimator: one history per track id (reset when an id is new; a new track's history is filled at
// once from the frames kept of the last speech_history_s, steered to its position), sets track::speech.
//
// Constructors allocate; every process/push/compute is noexcept and allocation-free (real-time safe).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "earshot/beam/tdoa.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/reduce/sector_maps.hpp"
#include "earshot/track/tracker.hpp"

namespace earshot {

inline constexpr double speech_history_s = 0.8;    ///< length of a track's feature window
inline constexpr double speech_smoothing_s = 0.5;  ///< time constant of a track's log-odds (recursive average)
inline constexpr double speech_low_hz = 80.0;      ///< analysed band of the steered spectrum
inline constexpr double speech_high_hz = 4000.0;
inline constexpr int speech_bands = 8;          ///< log-spaced bands from 100 Hz to 4 kHz (envelopes, flux)
inline constexpr int speech_num_features = 13;  ///< docs/speech.md "Features", in this order

/// The power |Y(k)|^2 of the delay-and-sum beam Y(k) = (1/M) sum_m X_m(k) exp(+i 2 pi k d_m(p) / N) toward `p`
/// (array frame), times the square of the bin's coherence with p, c(k) = |Y(k)|^2 / ((1/M) sum_m |X_m(k)|^2)
/// (a post-filter: bins held by a source elsewhere are suppressed), for bins [k_begin, k_end), into
/// power[0 .. k_end - k_begin). `bins`: the spectra's channels at those bins, channel c at
/// bins[c * (k_end - k_begin)]; N = frame_samples.
void steer_power(const cfloat* bins, int num_channels, int k_begin, int k_end, int frame_samples,
                 const delay_model& model, vec3 p, float* power) noexcept;

/// What one frame of a steered power spectrum contributes to the features.
struct speech_frame {
  std::array<float, speech_bands> band_db{};  ///< band energies, dB
  float total_db = 0;                         ///< energy of the analysed band, dB
  float harmonicity = 0;                      ///< harmonic peak-to-valley contrast at the best f0, dB
  float f0_hz = 0;                            ///< that f0 (80-400 Hz)
  float flatness_db = 0;                      ///< geometric / arithmetic mean of the power, dB (<= 0)
  float centroid_oct = 0;                     ///< spectral centroid, octaves above 100 Hz
};

class speech_features {
 public:
  speech_features(double sample_rate_hz, int frame_samples, int hop_samples);
  int bin_begin() const noexcept { return k_begin_; }
  int bin_end() const noexcept { return k_end_; }
  int capacity() const noexcept { return capacity_; }
  int size() const noexcept { return count_; }
  void reset() noexcept { count_ = 0; }
  /// Adds a frame: power[0 .. bin_end() - bin_begin()) (steer_power's output). May modify nothing else.
  void push(const float* power) noexcept;
  /// The window's features (speech_num_features, docs/speech.md) into f; zeros while fewer than 2 frames.
  void compute(float* f) const noexcept;
  const speech_frame& last() const noexcept;

 private:
  void analyse(const float* power, speech_frame& out) noexcept;
  const speech_frame& at(int i) const noexcept;  // i-th oldest frame in the window
  double bin_hz_, frame_rate_hz_;
  int k_begin_, k_end_, capacity_;
  int count_ = 0, head_ = 0;
  std::vector<speech_frame> ring_;
  std::array<int, speech_bands + 1> band_edge_{};  // bin offsets from k_begin_
  int smooth_half_;                                // half-width of the envelope's moving average, bins
  std::vector<float> db_, prefix_, residual_;
  std::vector<float> octave_;  // per bin: octaves above 100 Hz (for the centroid)
  std::vector<float> f0s_;
  struct tap {
    int bin;
    float frac, sign;
  };
  std::vector<tap> taps_;         // the harmonic sieve's taps, f0 by f0
  std::vector<int> tap_begin_;    // f0s_.size() + 1 offsets into taps_
  std::vector<int> harmonics_;    // harmonics per f0
  std::vector<float> cos_, sin_;  // exp(-i 2 pi j / capacity) for the modulation spectrum
};

/// The classifier's log-odds of speech for a window's features (src/speech/speech_weights.hpp: a logistic
/// regression over the standardised features x_i = (f_i - mu_i) / s_i plus a layer of tanh units), in [-30, 30].
float speech_logit(const float* features) noexcept;
/// 1 / (1 + exp(-speech_logit(features))).
float speech_probability(const float* features) noexcept;

/// Per-track speech probabilities for the pipeline.
class speech_estimator {
 public:
  explicit speech_estimator(const settings& s);
  /// Sets out.items[i].speech for each track, from this frame's spectra (the pipeline's last_spectra()).
  void process(const spectra& in, const delay_model& model, track_set& tracks) noexcept;
  int bin_begin() const noexcept { return k_begin_; }
  int bin_end() const noexcept { return k_end_; }

 private:
  struct slot {
    std::int64_t id = 0;  // 0: free
    bool seen = false;    // held by a track this frame
    float logit = 0;      // the recursive average of the classifier's log-odds
    speech_features features;
  };
  float smoothing_ = 1;
  int num_channels_, frame_samples_, k_begin_, k_end_, capacity_;
  std::vector<slot> slots_;
  std::vector<cfloat> past_;  // the last capacity_ frames' bins [k_begin, k_end) of every channel, a ring
  int past_count_ = 0, past_head_ = 0;
  std::vector<float> power_;
  std::array<float, speech_num_features> f_{};
};

/// Speech probability of each sector-map cell (docs/speech.md "Sector maps"): the largest speech of the tracks
/// whose position lies in the cell, 0 in a cell without a track. out[maps.values().size()] (same layout).
void sector_speech(const sector_mapper& maps, const track_set& tracks, float* out) noexcept;

}  // namespace earshot
