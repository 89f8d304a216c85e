// SPDX-License-Identifier: MIT
#include "earshot/beam/srp.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

namespace earshot {

namespace {

double weighting_exponent(const settings& s) {
  switch (s.weighting) {
    case weighting_kind::phat: return 1.0;
    case weighting_kind::none: return 0.0;
    case weighting_kind::phat_beta: return s.phat_beta;
  }
  return 1.0;
}

// Blackman-windowed sinc, |x| < half.
double interpolation_kernel(double x, int half) {
  if (std::abs(x) >= half) return 0.0;
  const double sinc = x == 0.0 ? 1.0 : std::sin(std::numbers::pi * x) / (std::numbers::pi * x);
  const double u = std::numbers::pi * x / half;
  return sinc * (0.42 + 0.5 * std::cos(u) + 0.08 * std::cos(2.0 * u));
}

// Hann-windowed frames make neighbouring bins correlated: about 1.5 bins per independent one.
constexpr double window_bin_correlation = 1.5;

}  // namespace

spectral_weighting::spectral_weighting(const settings& s)
    : num_channels_(s.num_channels), num_bins_(s.frame_samples / 2 + 1),
      band_(band_bins(s.band_low_hz, s.band_high_hz, s.frame_samples, s.sample_rate_hz)),
      beta_(weighting_exponent(s)),
      w_(static_cast<std::size_t>(num_channels_) * num_bins_),
      mag_(static_cast<std::size_t>(num_channels_) * num_bins_) {}

void spectral_weighting::process(const spectra& in) noexcept {
  constexpr float tiny = 1e-20f;
  for (int c = 0; c < num_channels_; ++c) {
    const cfloat* x = in.channel(c);
    const float* g = in.gain(c);
    cfloat* w = w_.data() + static_cast<std::size_t>(c) * num_bins_;
    float* m = mag_.data() + static_cast<std::size_t>(c) * num_bins_;
    for (int k = band_.first; k <= band_.last; ++k) {
      const float a = std::abs(x[k]);
      if (!(a > tiny) || g[k] <= 0.0f) {
        w[k] = 0.0f;
        m[k] = 0.0f;
        continue;
      }
      const float f = beta_ == 1.0 ? g[k] / a : beta_ == 0.0 ? g[k] : g[k] / std::pow(a, static_cast<float>(beta_));
      w[k] = x[k] * f;
      m[k] = a * f;
    }
  }
  // S = sum_k sum_{i<j} 2 m_i m_j = sum_k (sum m)^2 - sum m^2; the noise variance of an energy is
  // 2 sum_k sum_{i<j} m_i^2 m_j^2 / S^2 (independent random phases), times the window's bin correlation.
  double s = 0, v = 0;
  for (int k = band_.first; k <= band_.last; ++k) {
    double sum = 0, sum2 = 0, sum4 = 0;
    for (int c = 0; c < num_channels_; ++c) {
      const double m = mag_[static_cast<std::size_t>(c) * num_bins_ + k];
      sum += m;
      sum2 += m * m;
      sum4 += m * m * m * m;
    }
    s += sum * sum - sum2;
    v += sum2 * sum2 - sum4;
  }
  scale_ = s;
  noise_sigma_ = s > 0 ? static_cast<float>(std::sqrt(window_bin_correlation * v) / s) : 0.0f;
}

srp_frequency::srp_frequency(const settings& s, const tdoa_table& tdoa)
    : num_channels_(s.num_channels), frame_samples_(s.frame_samples),
      num_pairs_(static_cast<int>(tdoa.num_pairs())), pairs_(tdoa.pairs()), weighting_(s),
      ifft_(static_cast<std::size_t>(s.frame_samples), tdoa.num_pairs()),
      max_lag_(static_cast<int>(std::ceil(tdoa.max_abs())) + 1), up_(s.interpolation), half_taps_(8),
      row_(2 * max_lag_ * up_ + 2), num_points_(tdoa.num_points()) {
  kernel_.resize(static_cast<std::size_t>(up_) * 2 * half_taps_);
  for (int phase = 0; phase < up_; ++phase) {
    const double f = static_cast<double>(phase) / up_;
    for (int k = -half_taps_ + 1; k <= half_taps_; ++k)
      kernel_[static_cast<std::size_t>(phase * 2 * half_taps_ + (k + half_taps_ - 1))] =
          static_cast<float>(interpolation_kernel(f - k, half_taps_));
  }
  upsampled_.assign(static_cast<std::size_t>(num_pairs_) * row_, 0.0f);
  taps_.resize(num_points_ * num_pairs_);
  for (std::size_t p = 0; p < num_points_; ++p)
    for (int q = 0; q < num_pairs_; ++q) {
      const double pos = (tdoa.at(p, static_cast<std::size_t>(q)) + max_lag_) * up_;
      const int i0 = std::clamp(static_cast<int>(std::floor(pos)), 0, row_ - 2);
      taps_[p * num_pairs_ + q] = {static_cast<std::uint32_t>(q * row_ + i0), static_cast<float>(pos - i0)};
    }
}

void srp_frequency::process(const spectra& in, energy_map& out) noexcept {
  weighting_.process(in);
  const int num_bins = frame_samples_ / 2 + 1;
  const bin_range band = weighting_.band();
  cfloat* y = ifft_.input();
  std::memset(static_cast<void*>(y), 0, sizeof(cfloat) * static_cast<std::size_t>(num_bins) * num_pairs_);
  for (int q = 0; q < num_pairs_; ++q) {
    const cfloat* wi = weighting_.channel(pairs_[static_cast<std::size_t>(q)].first);
    const cfloat* wj = weighting_.channel(pairs_[static_cast<std::size_t>(q)].second);
    cfloat* yq = y + static_cast<std::size_t>(q) * num_bins;
    for (int k = band.first; k <= band.last; ++k) yq[k] = wi[k] * std::conj(wj[k]);
  }
  ifft_.execute();
  // Upsample lags [-max_lag_, max_lag_] of every pair's correlation.
  const int n = frame_samples_;
  for (int q = 0; q < num_pairs_; ++q) {
    const float* r = ifft_.output() + static_cast<std::size_t>(q) * n;
    float* u = upsampled_.data() + static_cast<std::size_t>(q) * row_;
    for (int t = 0; t < row_; ++t) {
      const int base = -max_lag_ + t / up_;
      const int phase = t % up_;
      if (phase == 0) {
        u[t] = r[((base % n) + n) % n];
        continue;
      }
      const float* h = kernel_.data() + static_cast<std::size_t>(phase) * 2 * half_taps_;
      float acc = 0.0f;
      for (int k = -half_taps_ + 1; k <= half_taps_; ++k) acc += r[(((base + k) % n) + n) % n] * h[k + half_taps_ - 1];
      u[t] = acc;
    }
  }
  const double scale = weighting_.scale();
  const float inv = scale > 0 ? static_cast<float>(1.0 / scale) : 0.0f;
  const float* up = upsampled_.data();
  const tap* tp = taps_.data();
  for (std::size_t p = 0; p < num_points_; ++p) {
    float acc = 0.0f;
    for (int q = 0; q < num_pairs_; ++q, ++tp) {
      const float a = up[tp->index], b = up[tp->index + 1];
      acc += a + tp->frac * (b - a);
    }
    out.values[p] = acc * inv;
  }
  out.noise_sigma = weighting_.noise_sigma();
}

float srp_frequency::correlation_at(std::size_t q, float tau) const noexcept {
  const double pos = (tau + max_lag_) * up_;
  const int i0 = std::clamp(static_cast<int>(std::floor(pos)), 0, row_ - 2);
  const float f = static_cast<float>(pos - i0);
  const float* u = upsampled_.data() + q * static_cast<std::size_t>(row_);
  const double scale = weighting_.scale();
  return scale > 0 ? static_cast<float>((u[i0] + f * (u[i0 + 1] - u[i0])) / scale) : 0.0f;
}

srp_time::srp_time(const settings& s, const sphere_grid& grid)
    : num_channels_(s.num_channels), frame_samples_(s.frame_samples), weighting_(s),
      ifft_(static_cast<std::size_t>(s.frame_samples), static_cast<std::size_t>(s.num_channels) * phases),
      sum_(static_cast<std::size_t>(s.frame_samples)), num_points_(grid.num_points()) {
  const auto mics = s.mics_array_frame();
  shift_.resize(num_points_ * num_channels_);
  phase_.resize(num_points_ * num_channels_);
  std::vector<double> d(mics.size());
  for (std::size_t p = 0; p < num_points_; ++p) {
    for (std::size_t m = 0; m < mics.size(); ++m)
      d[m] = delay_samples(grid.points()[p], mics[m], s.speed_of_sound_m_s, s.sample_rate_hz);
    const double first = *std::min_element(d.begin(), d.end());
    for (std::size_t m = 0; m < mics.size(); ++m) {
      const long eighths = std::lround((d[m] - first) * phases);
      shift_[p * num_channels_ + m] = static_cast<std::int32_t>(eighths / phases);
      phase_[p * num_channels_ + m] = static_cast<std::uint8_t>(eighths % phases);
    }
  }
}

void srp_time::process(const spectra& in, energy_map& out) noexcept {
  weighting_.process(in);
  const int n = frame_samples_, num_bins = n / 2 + 1;
  const bin_range band = weighting_.band();
  cfloat* x = ifft_.input();
  std::memset(static_cast<void*>(x), 0, sizeof(cfloat) * static_cast<std::size_t>(num_bins) * num_channels_ * phases);
  // Signal (c, phase) = channel c advanced by phase/8 samples: X(k) e^{+j 2 pi k d / n}.
  for (int c = 0; c < num_channels_; ++c) {
    const cfloat* w = weighting_.channel(c);
    for (int ph = 0; ph < phases; ++ph) {
      cfloat* dst = x + static_cast<std::size_t>(c * phases + ph) * num_bins;
      const double d = static_cast<double>(ph) / phases;
      for (int k = band.first; k <= band.last; ++k) {
        const double a = 2.0 * std::numbers::pi * k * d / n;
        dst[k] = w[k] * cfloat(static_cast<float>(std::cos(a)), static_cast<float>(std::sin(a)));
      }
    }
  }
  ifft_.execute();
  const float* sig = ifft_.output();
  const double norm_scale = weighting_.scale() * n;
  for (std::size_t p = 0; p < num_points_; ++p) {
    // y(n) = sum_m x_m(n + a_m): eq. (1) with the delays as advances; E = sum_n y(n)^2, eq. (2).
    double energy = 0, self = 0;
    std::fill(sum_.begin(), sum_.end(), 0.0f);
    for (int m = 0; m < num_channels_; ++m) {
      const int shift = shift_[p * num_channels_ + m];
      const float* s = sig + static_cast<std::size_t>(m * phases + phase_[p * num_channels_ + m]) * n;
      for (int i = 0; i + shift < n; ++i) {
        const float v = s[i + shift];
        sum_[static_cast<std::size_t>(i)] += v;
        self += static_cast<double>(v) * v;
      }
    }
    for (int i = 0; i < n; ++i) energy += static_cast<double>(sum_[static_cast<std::size_t>(i)]) * sum_[static_cast<std::size_t>(i)];
    out.values[p] = norm_scale > 0 ? static_cast<float>((energy - self) / (2.0 * norm_scale)) : 0.0f;
  }
  out.noise_sigma = weighting_.noise_sigma();
}

}  // namespace earshot
