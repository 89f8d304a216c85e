// SPDX-License-Identifier: MIT
#include "earshot/beam/srp.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <stdexcept>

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
      row_(2 * max_lag_ * up_ + 2), num_points_(tdoa.num_points()), mics_(s.mics_array_frame()),
      samples_per_m_(s.sample_rate_hz / s.speed_of_sound_m_s) {
  if (row_ > 65535) throw std::invalid_argument("array too large for the lag table (more than 65535 upsampled lags)");
  kernel_.resize(static_cast<std::size_t>(up_) * 2 * half_taps_);
  for (int phase = 0; phase < up_; ++phase) {
    const double f = static_cast<double>(phase) / up_;
    for (int k = -half_taps_ + 1; k <= half_taps_; ++k)
      kernel_[static_cast<std::size_t>(phase * 2 * half_taps_ + (k + half_taps_ - 1))] =
          static_cast<float>(interpolation_kernel(f - k, half_taps_));
  }
  upsampled_.assign(static_cast<std::size_t>(num_pairs_) * row_, 0.0f);
  linear_.assign(static_cast<std::size_t>(2 * (max_lag_ + half_taps_ + 1) + 1), 0.0f);
  index_.resize(num_points_ * num_pairs_);
  frac_.resize(num_points_ * num_pairs_);
  for (int q = 0; q < num_pairs_; ++q)
    for (std::size_t p = 0; p < num_points_; ++p) {
      const double pos = (tdoa.at(p, static_cast<std::size_t>(q)) + max_lag_) * up_;
      const int i0 = std::clamp(static_cast<int>(std::floor(pos)), 0, row_ - 2);
      index_[static_cast<std::size_t>(q) * num_points_ + p] = static_cast<std::uint16_t>(i0);
      frac_[static_cast<std::size_t>(q) * num_points_ + p] = static_cast<float>(pos - i0);
    }
}

void srp_frequency::process(const spectra& in, energy_map& out) noexcept {
  weighting_.process(in);
  const int num_bins = frame_samples_ / 2 + 1;
  const bin_range band = weighting_.band();
  // FFTW's c2r overwrites its input, so the bins outside the band are cleared every frame (measured: cheaper
  // than a plan with FFTW_PRESERVE_INPUT, which doubled the inverse transforms' time).
  cfloat* y = ifft_.input();
  std::memset(static_cast<void*>(y), 0, sizeof(cfloat) * static_cast<std::size_t>(num_bins) * num_pairs_);
  for (int q = 0; q < num_pairs_; ++q) {
    const cfloat* wi = weighting_.channel(pairs_[static_cast<std::size_t>(q)].first);
    const cfloat* wj = weighting_.channel(pairs_[static_cast<std::size_t>(q)].second);
    cfloat* yq = y + static_cast<std::size_t>(q) * num_bins;
    for (int k = band.first; k <= band.last; ++k) yq[k] = wi[k] * std::conj(wj[k]);
  }
  ifft_.execute();
  // Upsample lags [-max_lag_, max_lag_] of every pair's correlation: copy the lags the kernel reaches into a
  // straight buffer (negative lags sit at the end of the inverse FFT's output), then interpolate.
  const int n = frame_samples_;
  const int reach = max_lag_ + half_taps_ + 1;
  float* lin = linear_.data();
  for (int q = 0; q < num_pairs_; ++q) {
    const float* r = ifft_.output() + static_cast<std::size_t>(q) * n;
    for (int lag = -reach; lag <= reach; ++lag) lin[lag + reach] = r[lag < 0 ? lag + n : lag];
    float* u = upsampled_.data() + static_cast<std::size_t>(q) * row_;
    for (int t = 0; t < row_; ++t) {
      const int base = -max_lag_ + t / up_ + reach;
      const int phase = t % up_;
      if (phase == 0) {
        u[t] = lin[base];
        continue;
      }
      const float* h = kernel_.data() + static_cast<std::size_t>(phase) * 2 * half_taps_;
      const float* x = lin + base - half_taps_ + 1;
      float acc = 0.0f;
      for (int k = 0; k < 2 * half_taps_; ++k) acc += x[k] * h[k];
      u[t] = acc;
    }
  }
  recompute(out);
  out.noise_sigma = weighting_.noise_sigma();
}

void srp_frequency::recompute(energy_map& out) noexcept {
  const double scale = weighting_.scale();
  const float inv = scale > 0 ? static_cast<float>(1.0 / scale) : 0.0f;
  // Pair-major: the energy row stays in cache while each pair's small upsampled correlation is gathered.
  float* e = out.values.data();
  std::fill(out.values.begin(), out.values.end(), 0.0f);
  for (int q = 0; q < num_pairs_; ++q) {
    const float* u = upsampled_.data() + static_cast<std::size_t>(q) * row_;
    const std::uint16_t* idx = index_.data() + static_cast<std::size_t>(q) * num_points_;
    const float* fr = frac_.data() + static_cast<std::size_t>(q) * num_points_;
    for (std::size_t p = 0; p < num_points_; ++p) {
      const float a = u[idx[p]], b = u[idx[p] + 1];
      e[p] += a + fr[p] * (b - a);
    }
  }
  for (std::size_t p = 0; p < num_points_; ++p) e[p] *= inv;
}

bool srp_frequency::suppress(vec3 point, float width_samples) noexcept {
  double d[64];
  const std::size_t m = std::min<std::size_t>(mics_.size(), 64);
  for (std::size_t i = 0; i < m; ++i) d[i] = norm(point - mics_[i]) * samples_per_m_;
  for (int q = 0; q < num_pairs_; ++q) {
    const auto [i, j] = pairs_[static_cast<std::size_t>(q)];
    const double centre = (d[i] - d[j] + max_lag_) * up_;
    const int lo = std::max(0, static_cast<int>(std::ceil(centre - width_samples * up_)));
    const int hi = std::min(row_ - 1, static_cast<int>(std::floor(centre + width_samples * up_)));
    float* u = upsampled_.data() + static_cast<std::size_t>(q) * row_;
    for (int t = lo; t <= hi; ++t) u[t] = 0.0f;
  }
  return true;
}

float srp_frequency::energy_at(vec3 point) const noexcept {
  double d[64];
  const std::size_t m = std::min<std::size_t>(mics_.size(), 64);
  for (std::size_t i = 0; i < m; ++i) d[i] = norm(point - mics_[i]) * samples_per_m_;
  float acc = 0.0f;
  for (int q = 0; q < num_pairs_; ++q) {
    const auto [i, j] = pairs_[static_cast<std::size_t>(q)];
    const double pos = (d[i] - d[j] + max_lag_) * up_;
    const int i0 = std::clamp(static_cast<int>(std::floor(pos)), 0, row_ - 2);
    const float f = static_cast<float>(std::clamp(pos - i0, 0.0, 1.0));
    const float* u = upsampled_.data() + static_cast<std::size_t>(q) * row_;
    acc += u[i0] + f * (u[i0 + 1] - u[i0]);
  }
  const double scale = weighting_.scale();
  return scale > 0 ? static_cast<float>(acc / scale) : 0.0f;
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
      sum_(static_cast<std::size_t>(s.frame_samples)), num_points_(grid.num_points()), mics_(s.mics_array_frame()),
      samples_per_m_(s.sample_rate_hz / s.speed_of_sound_m_s) {
  shift_.resize(num_points_ * num_channels_);
  phase_.resize(num_points_ * num_channels_);
  for (std::size_t p = 0; p < num_points_; ++p)
    advances(grid.points()[p], &shift_[p * num_channels_], &phase_[p * num_channels_]);
}

void srp_time::advances(vec3 point, std::int32_t* shift, std::uint8_t* phase) const noexcept {
  // Each channel is advanced by its delay beyond the earliest one, in whole samples and 1/8 sample phases.
  double d[64];
  const int m = std::min(num_channels_, 64);
  double first = 1e300;
  for (int i = 0; i < m; ++i) first = std::min(first, d[i] = norm(point - mics_[static_cast<std::size_t>(i)]) * samples_per_m_);
  for (int i = 0; i < m; ++i) {
    const long eighths = std::lround((d[i] - first) * phases);
    shift[i] = static_cast<std::int32_t>(eighths / phases);
    phase[i] = static_cast<std::uint8_t>(eighths % phases);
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
  energy_scale_ = weighting_.scale() * n;
  for (std::size_t p = 0; p < num_points_; ++p)
    out.values[p] = energy_from(&shift_[p * num_channels_], &phase_[p * num_channels_]);
  out.noise_sigma = weighting_.noise_sigma();
}

float srp_time::energy_from(const std::int32_t* shift, const std::uint8_t* phase) const noexcept {
  // y(n) = sum_m x_m(n + a_m): eq. (1) with the delays as advances; E = sum_n y(n)^2, eq. (2); the constant K of
  // eq. (4) (each signal's own energy) is removed, leaving the cross terms on the frequency domain's scale.
  const int n = frame_samples_;
  const float* sig = ifft_.output();
  double energy = 0, self = 0;
  std::fill(sum_.begin(), sum_.end(), 0.0f);
  for (int m = 0; m < num_channels_; ++m) {
    const float* s = sig + static_cast<std::size_t>(m * phases + phase[m]) * n;
    for (int i = 0; i + shift[m] < n; ++i) {
      const float v = s[i + shift[m]];
      sum_[static_cast<std::size_t>(i)] += v;
      self += static_cast<double>(v) * v;
    }
  }
  for (int i = 0; i < n; ++i) energy += static_cast<double>(sum_[static_cast<std::size_t>(i)]) * sum_[static_cast<std::size_t>(i)];
  return energy_scale_ > 0 ? static_cast<float>((energy - self) / (2.0 * energy_scale_)) : 0.0f;
}

float srp_time::energy_at(vec3 point) const noexcept {
  std::int32_t shift[64];
  std::uint8_t phase[64];
  advances(point, shift, phase);
  return energy_from(shift, phase);
}

}  // namespace earshot
