// SPDX-License-Identifier: MIT
// The stationary noise's cross-spectrum N_ij(k) of every microphone pair, learnt where the noise reducer
// (dsp/noise_reducer.hpp) decides a bin holds noise only, and removed from each frame's X_i X_j* before the
// beamformer's PHAT normalisation (filter.noise_subtraction; beam/srp.hpp says what that does to the map).
// N_ij is a recursive average of X_i X_j* with a 2 s time constant (a plain mean over at least the first 0.5 s),
// each frame counted by 1 - p(k), p the noise reducer's presence decision spectra::presence (0 or 1); the noise's
// own power N_ii per channel is averaged the same way. Only the estimate's significant part is removed: shrunk by
// max(0, 1 - 1 / (M coh^2)), M = 2 x the average's weight (its effective frame count), coh its coherence, so
// that the random cross-spectrum an average of sensor noise keeps is not removed from every frame. A bin's
// average ages only in the frames it learns from (a fan heard only in a talker's pauses keeps its estimate).
// Per frame: begin_frame() once (rates from presence, N_ii from |X_i|), then pair(q).clean(b, c) for the pair's
// band bins. In: band bins of one frame. All per-frame calls are noexcept and allocation-free.
#pragma once

#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/filter/band_pass.hpp"

namespace earshot {

class noise_cross_spectra {
 public:
  /// pairs: the microphone pairs (i, j), as beam/tdoa.hpp mic_pairs(); the band and hop come from s.
  noise_cross_spectra(const settings& s, const std::vector<std::pair<int, int>>& pairs);

  /// This frame's update rate per band bin from presence[k] (full spectrum, num_bins), and the noise's power per
  /// channel from magnitude: num_channels rows of `stride` values |X_c(k)|, indexed by bin k.
  void begin_frame(const float* presence, const float* magnitude, int stride) noexcept;

  /// What clean() removed from one bin: the share kept of the estimate, and the estimate's magnitude |N|.
  struct removal {
    float keep;
    float learnt_abs;
  };

  /// One pair's estimates, for the bins of a frame after begin_frame().
  class pair_estimate {
   public:
    /// Band bin b (k - band().first): removes the significant part of the estimate learnt before this frame from
    /// c = X_i X_j* (this frame is cleaned by the previous estimate), then learns the uncleaned c.
    removal clean(std::size_t b, cfloat& c) const noexcept {
      const cfloat learnt = noise_[b];
      noise_[b] = learnt + rate_[b] * (c - learnt);
      // An average of M frames of incoherent noise keeps a random cross-spectrum of squared coherence ~1/M:
      // shrunk by max(0, 1 - 1 / (M coh^2)), ~1 for a fan, ~0 for sensor noise. coh^2 M > 1 as |N|^2 M > own, so
      // that one division serves (|N|^2 = norm(learnt)).
      const float own = power_i_[b] * power_j_[b];
      const float learnt2 = std::norm(learnt), weight = 2.0f * mass_[b] * learnt2;
      const float keep = own > 0.0f && weight > own ? 1.0f - own / weight : 0.0f;
      c -= learnt * keep;
      return {keep, std::sqrt(learnt2)};
    }

    /// The arrays clean() works on (band bins): for a loop that does clean() on every bin at once.
    cfloat* noise() const noexcept { return noise_; }
    const float* power_i() const noexcept { return power_i_; }
    const float* power_j() const noexcept { return power_j_; }
    const float* mass() const noexcept { return mass_; }
    const float* rate() const noexcept { return rate_; }

   private:
    friend class noise_cross_spectra;
    pair_estimate(cfloat* noise, const float* power_i, const float* power_j, const float* mass,
                  const float* rate) noexcept
        : noise_(noise), power_i_(power_i), power_j_(power_j), mass_(mass), rate_(rate) {}
    cfloat* noise_;
    const float *power_i_, *power_j_, *mass_, *rate_;
  };

  pair_estimate pair(std::size_t q) noexcept;
  /// The estimate N_q(k) of pair q (0 outside the band), for tests.
  cfloat at(std::size_t q, int k) const noexcept;
  bin_range band() const noexcept { return band_; }

 private:
  std::vector<std::pair<int, int>> pairs_;
  int num_channels_;
  bin_range band_;
  float keep_;                      // per-frame retention of the averages
  float min_mass_;                  // the update rate is at most 1 / min_mass_ (the start-up averages this many frames)
  std::vector<cfloat> noise_;       // num_pairs x band bins: N_ij
  std::vector<float> power_;        // num_channels x band bins: N_ii
  std::vector<float> mass_, rate_;  // band bins: the averages' total weight, and this frame's update rate
};

}  // namespace earshot
