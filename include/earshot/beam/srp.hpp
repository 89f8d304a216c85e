// SPDX-License-Identifier: MIT
// Steered response power (paper section 2, eqs. 1-5; ref. [6]) for every grid point of one frame.
//
// Frequency domain (srp_frequency, the default): the cross-spectrum of each pair (i, j) is
//   Y_ij(k) = w(k) A_ij(k) (X_i X_j* - N_ij(k)) / max(|X_i||X_j|, |N_ij(k)|),
//   A_ij(k) = g_i(k) g_j(k) (|X_i||X_j|)^(1 - beta)     (beta = 1: PHAT, 0: none, else PHAT-beta)
// where g are the filter stage's band gains and w its SNR weights (1 without noise reduction). N_ij is the
// significant part of the stationary noise's cross-spectrum (filter.noise_subtraction, with noise reduction; else
// 0), learnt where the noise reducer finds noise only (dsp/noise_cross_spectra.hpp).
// A coherent directional noise (a fan) puts the same X_i X_j* into every frame; removing its expectation before
// the PHAT normalisation leaves a zero-mean residual (after normalisation slightly negative at the fan), which no
// per-bin gain can do once PHAT has given every bin the same vote. The residual still fluctuates, with one sign
// in all pairs (one power |F(k)|^2 drives them), so the noise sigma adds 4 (sum_q r_q)^2 per bin (r_q = w A |N_q| /
// max(|X_i||X_j|, |N_q|)): a removed fan does not pass the activity test on its residual. Without subtraction,
// Y = W_i W_j* with the per-channel W_i = sqrt(w) g_i X_i / |X_i|^beta (per channel, as cheap as one weighting per
// channel). The cross-spectra go back to cross-correlations R_ij by inverse FFT (eq. 5), which are upsampled around lag
// 0 by windowed-sinc interpolation; the energy of a point p is the sum over pairs of R_ij at that point's TDOA
// tau_ij(p) (eq. 4 without its constant), read with linear interpolation on the upsampled lags. Energies are divided by
// S = sum over pairs and band bins of 2 A_ij (the weight w left out), so they lie in [-1, 1]: 1 when all pairs are
// perfectly coherent at the point's delays and every bin has weight 1; frames whose bins are mostly noise or
// reverberant tail count for less in the two-step average.
//
// Time domain (srp_time, the reference): delay-and-sum of the same weighted signals (eqs. 1-2), with fractional
// delays quantised to 1/8 sample, E = sum_n y(n)^2, reported as (E - K) / 2 on the same scale as the frequency
// domain. Costs O(points x frame x mics): slow, for checks.
//
// process() of both is noexcept and allocation-free.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/beam/lag_search.hpp"
#include "earshot/beam/peak.hpp"
#include "earshot/beam/tdoa.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/dsp/fft.hpp"
#include "earshot/filter/band_pass.hpp"
#include "earshot/filter/noise_cross_spectra.hpp"

namespace earshot {

/// The time domain's weighted channel spectra W_i = sqrt(w) g_i X_i / |X_i|^beta and the normalisation (no noise
/// subtraction: delay-and-sum has no pair cross-spectra).
class spectral_weighting {
 public:
  spectral_weighting(const settings& s);
  /// Fills weighted() and returns S (see above) through scale(), and the noise sigma.
  void process(const spectra& in) noexcept;
  const std::vector<cfloat>& weighted() const noexcept { return w_; }
  const cfloat* channel(int c) const noexcept { return w_.data() + static_cast<std::size_t>(c) * num_bins_; }
  double scale() const noexcept { return scale_; }
  float noise_sigma() const noexcept { return noise_sigma_; }
  bin_range band() const noexcept { return band_; }
  int num_bins() const noexcept { return num_bins_; }

 private:
  int num_channels_, num_bins_;
  bin_range band_;
  double beta_;
  bool weighted_;  // filter.noise_reduction: the spectra carry SNR weights
  std::vector<cfloat> w_;
  std::vector<float> mag_;  // |W_i(k)|
  double scale_ = 0;
  float noise_sigma_ = 0;
};

/// What the pipeline needs of a beamformer: the map of a frame, and the energy at any point of space for the
/// frame last processed (used to refine the peak between grid points).
class srp_beamformer {
 public:
  virtual ~srp_beamformer() = default;
  virtual void process(const spectra& in, energy_map& out) noexcept = 0;
  virtual float energy_at(vec3 point) const noexcept = 0;
  /// energy_at of each of n points, into out[n] (the same values); the frequency domain evaluates four at a time.
  virtual void energies_at(const vec3* points, int n, float* out) const noexcept {
    for (int i = 0; i < n; ++i) out[i] = energy_at(points[i]);
  }
  /// Removes a found source's contribution from the frame last processed (ref. [6]: the cross-correlation of
  /// every pair is zeroed within +-width_samples of that source's TDOA), so that a later search finds the next
  /// source and not a sidelobe of this one. With noise reduction (SNR weights), the frequency domain first
  /// subtracts the source's modelled correlation from every pair (the transform of the frame's weighted band,
  /// scaled to the pair's value at the source's TDOA): a narrow weighted band has wide, strong sidelobes that
  /// the zeroing alone leaves as false sources. Returns false when the beamformer cannot do it.
  virtual bool suppress(vec3 /*point*/, float /*width_samples*/) noexcept { return false; }
  /// Recomputes the map from the (suppressed) correlations of the frame last processed.
  virtual void recompute(energy_map& /*out*/) noexcept {}

  /// Whether the beamformer finds the grid's maxima without the whole map (the frequency domain: coarse to fine,
  /// beam/lag_search.hpp). Then prepare(), best(), grid_energy() and frame_map() below are available.
  virtual bool searches() const noexcept { return false; }
  /// Like process() without the map: only out.noise_sigma is set (out.values are left as they were).
  virtual void prepare(const spectra& in, energy_map& out) noexcept { process(in, out); }
  /// The k grid points of largest energy (on the map's scale) of the frame last processed, after the
  /// suppressions so far, largest first; returns how many.
  virtual int best(int /*k*/, peak_result* /*out*/) noexcept { return 0; }
  /// The energy of grid point p in the frame last processed as it was before any suppression (the map's value).
  virtual float grid_energy(std::size_t /*p*/) const noexcept { return 0.0f; }
  /// The whole map of the frame last processed, before any suppression (what process() gave).
  virtual void frame_map(energy_map& /*out*/) const noexcept {}
};

class srp_frequency final : public srp_beamformer {
 public:
  srp_frequency(const settings& s, const tdoa_table& tdoa);
  void process(const spectra& in, energy_map& out) noexcept override;
  float energy_at(vec3 point) const noexcept override;
  void energies_at(const vec3* points, int n, float* out) const noexcept override;
  bool suppress(vec3 point, float width_samples) noexcept override;
  void recompute(energy_map& out) noexcept override;
  bool searches() const noexcept override { return true; }
  void prepare(const spectra& in, energy_map& out) noexcept override;
  int best(int k, peak_result* out) noexcept override;
  float grid_energy(std::size_t p) const noexcept override;
  void frame_map(energy_map& out) const noexcept override;
  /// The frame's upsampled correlations before any suppression (num_pairs x layout().row), and the factor that
  /// puts their sums on the map's scale (1 / S): the two-step average sums these instead of whole maps.
  const float* frame_rows() const noexcept { return upsampled_.data(); }
  float frame_scale() const noexcept { return scale_ > 0 ? static_cast<float>(1.0 / scale_) : 0.0f; }
  const lag_layout& layout() const noexcept { return layout_; }
  lag_search& search() noexcept { return search_; }
  static constexpr int max_best = 8;  ///< best()'s k at most
  /// The upsampled cross-correlation of pair q at lag tau (samples), as used for the map (for tests).
  float correlation_at(std::size_t q, float tau) const noexcept;
  /// The noise cross-spectrum estimate N_q(k) of pair q (0 without noise subtraction), for tests.
  cfloat noise_cross_spectrum(std::size_t q, int k) const noexcept;
  /// The normalisation S of the frame last processed.
  double scale() const noexcept { return scale_; }

 private:
  int num_channels_, frame_samples_, num_pairs_, num_bins_;
  std::vector<std::pair<int, int>> pairs_;
  bin_range band_;
  double beta_;
  bool weighted_;                             // filter.noise_reduction: the spectra carry SNR weights
  spectral_weighting weighting_;              // without noise subtraction: the per-channel W_i, Y = W_i W_j*
  std::optional<noise_cross_spectra> noise_;  // with noise subtraction: N_ij
  std::vector<float> mag_, root_;             // num_channels x num_bins: |X_i|, |X_i|^(1 - beta)
  std::vector<float> residual_;               // band bins: sum over pairs of the removed noise's share of Y (for sigma)
  std::vector<float> amp_, power_;            // band bins, one pair: A where Y is set, and |Y|^2 (to sum)
  double scale_ = 0;
  float noise_sigma_ = 0;
  std::vector<float> psf_weight_;  // band bins: w(k) sum_{i<j} g_i g_j of the frame last processed
  std::vector<float> psf_;         // its correlation at lags j / up_, j in [-psf_reach_, psf_reach_], peak 1
  int psf_reach_ = 0;
  bool psf_ready_ = false;
  std::unique_ptr<inverse_real_fft> psf_fft_;  // size up_ x frame_samples_, for psf_ (with noise reduction)
  void point_spread() noexcept;                // psf_ from psf_weight_
  inverse_real_fft ifft_;
  lag_layout layout_;
  int max_lag_;                   // lags [-max_lag_, max_lag_] are kept
  int up_;                        // upsampling factor
  int half_taps_;                 // interpolation kernel half length
  int row_;                       // upsampled values per pair
  std::vector<float> kernel_;     // up_ phases x 2 half_taps_
  std::vector<float> upsampled_;  // num_pairs x row_: the frame's correlations
  std::vector<float> work_;       // the same with the found sources suppressed
  const float* current_;          // what energy_at, best and recompute read: upsampled_ or work_
  std::vector<float> linear_;     // one pair's lags [-max_lag_ - half_taps_ - 1, ...], straight
  lag_search search_;             // each grid point's lags, and the coarse-to-fine search
  std::vector<lag_search::hit> hits_;
  delay_model delays_;                                     // for points between the grid's (energy_at, suppress)
  void cross_spectra(const spectra& in) noexcept;          // into ifft_.input(); sets scale_, noise_sigma_
  void cross_spectra_cleaned(const spectra& in) noexcept;  // the same with the noise cross-spectra removed
  void upsample() noexcept;                                // ifft_.output() -> upsampled_
  void point_spread_weights(const spectra& in) noexcept;   // psf_weight_ (with noise reduction)
  /// Position of pair q's TDOA on the upsampled lag axis, (d_i - d_j + max_lag_) * up_, from delay_model::delays().
  double lag_position(const double* d, int q) const noexcept {
    const auto [i, j] = pairs_[static_cast<std::size_t>(q)];
    return (d[i] - d[j] + max_lag_) * up_;
  }
};

class srp_time final : public srp_beamformer {
 public:
  srp_time(const settings& s, const sphere_grid& grid);
  void process(const spectra& in, energy_map& out) noexcept override;
  float energy_at(vec3 point) const noexcept override;

 private:
  static constexpr int phases = 8;
  int num_channels_, frame_samples_;
  spectral_weighting weighting_;
  inverse_real_fft ifft_;            // num_channels * phases signals
  std::vector<std::int32_t> shift_;  // num_points x num_channels: whole-sample advance
  std::vector<std::uint8_t> phase_;  // num_points x num_channels: fractional advance in 1/8 samples
  mutable std::vector<float> sum_;
  std::size_t num_points_;
  delay_model delays_;
  double energy_scale_ = 0;
  float energy_from(const std::int32_t* shift, const std::uint8_t* phase) const noexcept;
  void advances(vec3 point, std::int32_t* shift, std::uint8_t* phase) const noexcept;
};

}  // namespace earshot
