// SPDX-License-Identifier: MIT
#include "earshot/beam/srp.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstring>
#include <numbers>
#include <stdexcept>

namespace earshot {

namespace {

double weighting_exponent(const settings& s) {
  switch (s.weighting) {
    case weighting_kind::phat:
      return 1.0;
    case weighting_kind::none:
      return 0.0;
    case weighting_kind::phat_beta:
      return s.phat_beta;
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

constexpr float tiny = 1e-20f;

// clamp(floor(x), 0, hi) for hi >= 0 without the floor: truncation differs from it only for negative non-integers,
// which the clamp sends to 0 either way.
inline int clamped_index(double x, int hi) noexcept { return std::clamp(static_cast<int>(x), 0, hi); }

// One pair's band-bin inputs (complex values as interleaved floats), for pair_bins.
struct pair_inputs {
  const float *xi, *xj, *gi, *gj, *mi, *mj, *ri, *rj, *wt;  // spectra, band gains, |X|, |X|^(1 - beta), SNR weights
  const float *power_i, *power_j, *mass, *rate;             // noise_cross_spectra::pair_estimate's
};

// One pair's band bins: c = X_i X_j*, the significant part of the learnt noise cross-spectrum removed and the
// estimate updated with the uncleaned c (the arithmetic of noise_cross_spectra::pair_estimate::clean), then
// Y = w A c / max(|X_i||X_j|, keep |N|). Bins where either magnitude is below `tiny` keep Y = 0 and the estimate.
// Out per bin: the residual's share (added to residual), A where Y is set (amp), |Y|^2 (power).
// Written for the compiler's vectoriser (four bins at a time with SSE): no branch, every select a 0/1 factor or a
// choice between values already computed (GCC does not speculate a float operation out of a select: it might
// trap), every denominator nonzero, min(1, a / n) as a / max(n, a) (equal for a >= 0, n > 0); and this file is
// compiled with -fno-math-errno (CMakeLists.txt), without which sqrt stays scalar. Same values as the
// bin-by-bin loop it replaced.
// Cloned for AVX2 (eight bins at a time where the CPU has it, chosen once at load time): the same IEEE operations
// per bin (the avx2 target has no FMA, so nothing is contracted), so the same values as the SSE2 baseline's.
__attribute__((target_clones("avx2", "default"))) void pair_bins(const pair_inputs& in, int count,
                                                                 float* __restrict noise, float* __restrict y,
                                                                 float* __restrict residual, float* __restrict amp_out,
                                                                 float* __restrict power_out) noexcept {
  const float* __restrict xi = in.xi;
  const float* __restrict xj = in.xj;
  const float* __restrict gi = in.gi;
  const float* __restrict gj = in.gj;
  const float* __restrict mi = in.mi;
  const float* __restrict mj = in.mj;
  const float* __restrict ri = in.ri;
  const float* __restrict rj = in.rj;
  const float* __restrict wt = in.wt;
  const float* __restrict pi = in.power_i;
  const float* __restrict pj = in.power_j;
  const float* __restrict mass = in.mass;
  const float* __restrict rate = in.rate;
  for (int b = 0; b < count; ++b) {
    const float valid = (mi[b] > tiny ? 1.0f : 0.0f) * (mj[b] > tiny ? 1.0f : 0.0f);
    const float ar = xi[2 * b], ai = xi[2 * b + 1], br = xj[2 * b], bi = xj[2 * b + 1];
    float cr = ar * br + ai * bi, ci = ai * br - ar * bi;
    const float prod = mi[b] * mj[b];
    const float amp = gi[b] * gj[b] * ri[b] * rj[b];
    const float lr = noise[2 * b], li = noise[2 * b + 1];
    const float rt = rate[b] * valid, w = wt[b];
    noise[2 * b] = lr + rt * (cr - lr);
    noise[2 * b + 1] = li + rt * (ci - li);
    const float own = pi[b] * pj[b];
    const float learnt2 = lr * lr + li * li, weight = 2.0f * mass[b] * learnt2;
    const float significant = (own > 0.0f ? 1.0f : 0.0f) * (weight > own ? 1.0f : 0.0f);
    const float larger = weight > own ? weight : own;
    const float keep = significant * (1.0f - own / (larger + (1.0f - significant)));
    cr -= lr * keep;
    ci -= li * keep;
    const float learnt_abs = std::sqrt(learnt2);
    const float removed = keep * learnt_abs;
    const float kept_norm = prod > removed ? prod : removed;
    const float norm = kept_norm * valid + (1.0f - valid);
    const float upper = norm > learnt_abs ? norm : learnt_abs;
    residual[b] += valid * (w * amp * (learnt_abs / upper));
    const float used = amp > 0.0f ? valid : 0.0f;
    const float f = used * (w * amp / norm);
    const float yr = cr * f, yi = ci * f;
    y[2 * b] = yr;
    y[2 * b + 1] = yi;
    amp_out[b] = used * amp;
    power_out[b] = yr * yr + yi * yi;
  }
}

// Sum of n floats in double, four at a time (vectorised; differs from a sequential sum only in the double's last
// bits).
double block_sum(const float* x, int n) noexcept {
  double acc[4] = {0, 0, 0, 0};
  int k = 0;
  for (; k + 4 <= n; k += 4)
    for (int j = 0; j < 4; ++j) acc[j] += static_cast<double>(x[k + j]);
  for (; k < n; ++k) acc[0] += static_cast<double>(x[k]);
  return (acc[0] + acc[1]) + (acc[2] + acc[3]);
}

}  // namespace

spectral_weighting::spectral_weighting(const settings& s)
    : num_channels_(s.num_channels),
      num_bins_(s.frame_samples / 2 + 1),
      band_(band_bins(s.band_low_hz, s.band_high_hz, s.frame_samples, s.sample_rate_hz)),
      beta_(weighting_exponent(s)),
      weighted_(s.noise_reduction),
      w_(static_cast<std::size_t>(num_channels_) * num_bins_),
      mag_(static_cast<std::size_t>(num_channels_) * num_bins_) {}

void spectral_weighting::process(const spectra& in) noexcept {
  const float* wt = in.weight.data();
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
      w[k] = x[k] * (weighted_ ? f * std::sqrt(wt[k]) : f);  // W_i W_j* carries the SNR weight w once
      m[k] = a * f;  // without the weight: S is the frame's largest possible sum
    }
  }
  // S = sum_k sum_{i<j} 2 m_i m_j = sum_k (sum m)^2 - sum m^2; the noise variance of an energy is
  // 2 sum_k sum_{i<j} |W_i|^2 |W_j|^2 / S^2 (independent random phases), times the window's bin correlation.
  double s = 0, v = 0;
  for (int k = band_.first; k <= band_.last; ++k) {
    double sum = 0, sum2 = 0, sum4 = 0;
    for (int c = 0; c < num_channels_; ++c) {
      const double m = mag_[static_cast<std::size_t>(c) * num_bins_ + k];
      sum += m;
      sum2 += m * m;
      sum4 += m * m * m * m;
    }
    const double w2 = weighted_ ? static_cast<double>(wt[k]) * wt[k] : 1.0;
    s += sum * sum - sum2;
    v += w2 * (sum2 * sum2 - sum4);
  }
  scale_ = s;
  noise_sigma_ = s > 0 ? static_cast<float>(std::sqrt(window_bin_correlation * v) / s) : 0.0f;
}

srp_frequency::srp_frequency(const settings& s, const tdoa_table& tdoa)
    : num_channels_(s.num_channels),
      frame_samples_(s.frame_samples),
      num_pairs_(static_cast<int>(tdoa.num_pairs())),
      num_bins_(s.frame_samples / 2 + 1),
      pairs_(tdoa.pairs()),
      band_(band_bins(s.band_low_hz, s.band_high_hz, s.frame_samples, s.sample_rate_hz)),
      beta_(weighting_exponent(s)),
      weighted_(s.noise_reduction),
      weighting_(s),
      mag_(static_cast<std::size_t>(num_channels_) * num_bins_, 0.0f),
      root_(static_cast<std::size_t>(num_channels_) * num_bins_, 0.0f),
      ifft_(static_cast<std::size_t>(s.frame_samples), tdoa.num_pairs()),
      layout_(tdoa, s.interpolation),
      max_lag_(layout_.max_lag),
      up_(layout_.up),
      half_taps_(8),
      row_(layout_.row),
      search_(tdoa.grid(), tdoa, layout_),
      delays_(tdoa.model()) {
  if (s.noise_reduction && s.noise_subtraction) {
    noise_.emplace(s, pairs_);
    residual_.assign(static_cast<std::size_t>(band_.count()), 0.0f);
    amp_.assign(residual_.size(), 0.0f);
    power_.assign(residual_.size(), 0.0f);
  }
  if (weighted_) {
    psf_weight_.assign(static_cast<std::size_t>(band_.count()), 0.0f);
    psf_reach_ = 2 * max_lag_ * up_ + 2;
    psf_.assign(static_cast<std::size_t>(2 * psf_reach_ + 1), 0.0f);
    psf_fft_ = std::make_unique<inverse_real_fft>(static_cast<std::size_t>(up_) * frame_samples_, 1);
  }
  kernel_.resize(static_cast<std::size_t>(up_) * 2 * half_taps_);
  for (int phase = 0; phase < up_; ++phase) {
    const double f = static_cast<double>(phase) / up_;
    for (int k = -half_taps_ + 1; k <= half_taps_; ++k)
      kernel_[static_cast<std::size_t>(phase * 2 * half_taps_ + (k + half_taps_ - 1))] =
          static_cast<float>(interpolation_kernel(f - k, half_taps_));
  }
  upsampled_.assign(static_cast<std::size_t>(num_pairs_) * row_, 0.0f);
  work_.assign(upsampled_.size(), 0.0f);
  current_ = upsampled_.data();
  linear_.assign(static_cast<std::size_t>(2 * (max_lag_ + half_taps_ + 1) + 1), 0.0f);
  hits_.resize(static_cast<std::size_t>(max_best));
}

void srp_frequency::prepare(const spectra& in, energy_map& out) noexcept {
  if (noise_)
    cross_spectra_cleaned(in);
  else
    cross_spectra(in);
  point_spread_weights(in);
  ifft_.execute();
  upsample();
  current_ = upsampled_.data();
  out.noise_sigma = noise_sigma_;
}

void srp_frequency::process(const spectra& in, energy_map& out) noexcept {
  prepare(in, out);
  frame_map(out);
}

int srp_frequency::best(int k, peak_result* out) noexcept {
  k = std::min(k, static_cast<int>(hits_.size()));
  const int n = search_.best(current_, k, hits_.data());
  const float inv = frame_scale();
  for (int i = 0; i < n; ++i) {
    out[i].index = hits_[static_cast<std::size_t>(i)].index;
    out[i].energy = hits_[static_cast<std::size_t>(i)].energy * inv;
  }
  return n;
}

float srp_frequency::grid_energy(std::size_t p) const noexcept {
  return search_.energy(upsampled_.data(), p) * frame_scale();
}

void srp_frequency::frame_map(energy_map& out) const noexcept {
  search_.map(upsampled_.data(), frame_scale(), out.values.data());
}

void srp_frequency::cross_spectra(const spectra& in) noexcept {
  // Y = W_i W_j* from the per-channel weighted spectra (W carries sqrt(w), so Y carries the SNR weight once).
  weighting_.process(in);
  const int num_bins = num_bins_;
  // FFTW's c2r overwrites its input, so the bins outside the band are cleared every frame (measured: cheaper
  // than a plan with FFTW_PRESERVE_INPUT, which doubled the inverse transforms' time).
  cfloat* y = ifft_.input();
  std::memset(static_cast<void*>(y), 0, sizeof(cfloat) * static_cast<std::size_t>(num_bins) * num_pairs_);
  for (int q = 0; q < num_pairs_; ++q) {
    const cfloat* wi = weighting_.channel(pairs_[static_cast<std::size_t>(q)].first);
    const cfloat* wj = weighting_.channel(pairs_[static_cast<std::size_t>(q)].second);
    cfloat* yq = y + static_cast<std::size_t>(q) * num_bins;
    for (int k = band_.first; k <= band_.last; ++k) yq[k] = wi[k] * std::conj(wj[k]);
  }
  scale_ = weighting_.scale();
  noise_sigma_ = weighting_.noise_sigma();
}

void srp_frequency::cross_spectra_cleaned(const spectra& in) noexcept {
  const int num_bins = num_bins_;
  const bin_range band = band_;
  const float* wt = in.weight.data();
  // Per channel: |X_i| and |X_i|^(1 - beta).
  for (int c = 0; c < num_channels_; ++c) {
    const cfloat* x = in.channel(c);
    float* m = mag_.data() + static_cast<std::size_t>(c) * num_bins;
    float* r = root_.data() + static_cast<std::size_t>(c) * num_bins;
    for (int k = band.first; k <= band.last; ++k) {
      m[k] = std::sqrt(std::norm(x[k]));
      r[k] = beta_ == 1.0 ? 1.0f : beta_ == 0.0 ? m[k] : std::pow(m[k], static_cast<float>(1.0 - beta_));
    }
  }
  noise_->begin_frame(in.presence.data(), mag_.data(), num_bins);
  // FFTW's c2r overwrites its input, so the bins outside the band are cleared every frame (measured: cheaper
  // than a plan with FFTW_PRESERVE_INPUT, which doubled the inverse transforms' time); every band bin is written.
  cfloat* y = ifft_.input();
  for (int q = 0; q < num_pairs_; ++q) {
    cfloat* yq = y + static_cast<std::size_t>(q) * num_bins;
    std::fill(yq, yq + band.first, cfloat(0.0f, 0.0f));
    std::fill(yq + band.last + 1, yq + num_bins, cfloat(0.0f, 0.0f));
  }
  double s = 0, v = 0;
  std::fill(residual_.begin(), residual_.end(), 0.0f);
  const int count = band.count();
  for (int q = 0; q < num_pairs_; ++q) {
    const auto [i, j] = pairs_[static_cast<std::size_t>(q)];
    const std::size_t off_i = static_cast<std::size_t>(i) * num_bins + static_cast<std::size_t>(band.first);
    const std::size_t off_j = static_cast<std::size_t>(j) * num_bins + static_cast<std::size_t>(band.first);
    const noise_cross_spectra::pair_estimate nq = noise_->pair(static_cast<std::size_t>(q));
    const pair_inputs p{reinterpret_cast<const float*>(in.channel(i) + band.first),
                        reinterpret_cast<const float*>(in.channel(j) + band.first),
                        in.gain(i) + band.first,
                        in.gain(j) + band.first,
                        mag_.data() + off_i,
                        mag_.data() + off_j,
                        root_.data() + off_i,
                        root_.data() + off_j,
                        wt + band.first,
                        nq.power_i(),
                        nq.power_j(),
                        nq.mass(),
                        nq.rate()};
    pair_bins(p, count, reinterpret_cast<float*>(nq.noise()),
              reinterpret_cast<float*>(y + static_cast<std::size_t>(q) * num_bins + band.first), residual_.data(),
              amp_.data(), power_.data());
    s += block_sum(amp_.data(), count);
    v += block_sum(power_.data(), count);
  }
  // S = sum over pairs and bins of 2 A; the noise variance of an energy is 2 sum |Y|^2 / S^2 (independent random
  // phases), times the window's bin correlation. The residual of a removed coherent noise is correlated across
  // pairs: at the points its delays line up, the pairs' fluctuations add in amplitude, a variance of
  // 4 (sum_q r_q)^2 per bin (r_q: the removed noise's share of Y_q, full coherence assumed) instead of the
  // random-phase 2 sum_q |Y_q|^2. Both are counted (an upper bound). Without a subtracted noise (r = 0) this is
  // the plain random-phase variance.
  for (int k = band.first; k <= band.last; ++k) {
    const double r = residual_[static_cast<std::size_t>(k - band.first)];
    v += 2.0 * r * r;  // v is half the variance (see below)
  }
  scale_ = 2.0 * s;
  noise_sigma_ = scale_ > 0 ? static_cast<float>(std::sqrt(window_bin_correlation * 2.0 * v) / scale_) : 0.0f;
}

void srp_frequency::point_spread_weights(const spectra& in) noexcept {
  // With noise reduction, the weights w(k) concentrate a frame on the few bins where a source is strong; the
  // correlation a single source leaves in a pair is then the transform of that narrow weighted band, with wide,
  // strong sidelobes. Its spectrum is kept here (w times the band gains' pair amplitude sum_{i<j} g_i g_j, the
  // same for every pair up to a constant) for suppress(); the correlation itself is computed only when needed.
  psf_ready_ = false;
  if (!weighted_) return;
  const float* wt = in.weight.data();
  for (int k = band_.first; k <= band_.last; ++k) {
    double sum = 0, sum2 = 0;
    for (int c = 0; c < num_channels_; ++c) {
      const double g = in.gain(c)[k];
      sum += g;
      sum2 += g * g;
    }
    const double w = std::clamp(static_cast<double>(wt[k]), 0.0, 1.0);
    psf_weight_[static_cast<std::size_t>(k - band_.first)] = static_cast<float>(0.5 * w * (sum * sum - sum2));
  }
}

void srp_frequency::upsample() noexcept {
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
}

cfloat srp_frequency::noise_cross_spectrum(std::size_t q, int k) const noexcept {
  return noise_ ? noise_->at(q, k) : cfloat(0.0f, 0.0f);
}

void srp_frequency::recompute(energy_map& out) noexcept { search_.map(current_, frame_scale(), out.values.data()); }

void srp_frequency::point_spread() noexcept {
  // P(x) = sum_k a_k cos(2 pi k x / n) / sum_k a_k: the correlation a single coherent source leaves in a pair
  // whose bins carry the frame's weights, centred on its delay. On the upsampled lags x = j / up it is one real
  // inverse transform of size up n (FFTW's c2r doubles the bins k > 0: they enter halved), read at j <= reach.
  double total = 0;
  for (float a : psf_weight_) total += a;
  const auto inv = static_cast<float>(total > 0 ? 1.0 / total : 0.0);
  cfloat* in = psf_fft_->input();
  std::memset(static_cast<void*>(in), 0, sizeof(cfloat) * psf_fft_->num_bins());
  for (int k = band_.first; k <= band_.last; ++k) {
    const float a = psf_weight_[static_cast<std::size_t>(k - band_.first)];
    in[k] = cfloat(k == 0 ? a : 0.5f * a, 0.0f);
  }
  psf_fft_->execute();
  const float* out = psf_fft_->output();
  for (int j = 0; j <= psf_reach_; ++j) {
    const float v = out[j] * inv;
    psf_[static_cast<std::size_t>(psf_reach_ + j)] = v;
    psf_[static_cast<std::size_t>(psf_reach_ - j)] = v;
  }
  psf_ready_ = true;
}

bool srp_frequency::suppress(vec3 point, float width_samples) noexcept {
  double d[delay_model::max_mics];
  delays_.delays(point, d);
  if (weighted_ && !psf_ready_) point_spread();
  if (current_ != work_.data()) {  // the frame's own correlations stay as they were, for its map
    std::copy(upsampled_.begin(), upsampled_.end(), work_.begin());
    current_ = work_.data();
  }
  for (int q = 0; q < num_pairs_; ++q) {
    const double centre = lag_position(d, q);
    float* u = work_.data() + static_cast<std::size_t>(q) * row_;
    if (weighted_) {
      // The source's whole correlation (its main lobe and the sidelobes a narrow weighted band gives it) is
      // removed, scaled to the pair's value at its delay; the zeroing below then clears what the model missed.
      const int i0 = clamped_index(centre, row_ - 2);
      const float f = static_cast<float>(std::clamp(centre - i0, 0.0, 1.0));
      const float alpha = std::max(0.0f, u[i0] + f * (u[i0 + 1] - u[i0]));
      const float* psf = psf_.data();
      for (int t = 0; t < row_; ++t) {
        const double x = t - centre + psf_reach_;
        const int j = clamped_index(x, 2 * psf_reach_ - 1);
        const auto g = static_cast<float>(x - j);
        u[t] -= alpha * (psf[j] + g * (psf[j + 1] - psf[j]));
      }
    }
    const int lo = std::max(0, static_cast<int>(std::ceil(centre - width_samples * up_)));
    const int hi = std::min(row_ - 1, static_cast<int>(std::floor(centre + width_samples * up_)));
    for (int t = lo; t <= hi; ++t) u[t] = 0.0f;
  }
  return true;
}

float srp_frequency::energy_at(vec3 point) const noexcept {
  double d[delay_model::max_mics];
  delays_.delays(point, d);
  float acc = 0.0f;
  for (int q = 0; q < num_pairs_; ++q) {
    const double pos = lag_position(d, q);
    const int i0 = clamped_index(pos, row_ - 2);
    const float f = static_cast<float>(std::clamp(pos - i0, 0.0, 1.0));
    const float* u = current_ + static_cast<std::size_t>(q) * row_;
    acc += u[i0] + f * (u[i0 + 1] - u[i0]);
  }
  return scale_ > 0 ? static_cast<float>(acc / scale_) : 0.0f;
}

void srp_frequency::energies_at(const vec3* points, int n, float* out) const noexcept {
  // Four points at a time: four independent sums (one alone waits on each float add's latency), each over the
  // pairs in the same order with the same operations as energy_at, so every value is energy_at's.
  int i = 0;
  for (; i + 4 <= n; i += 4) {
    double d[4][delay_model::max_mics];
    for (int k = 0; k < 4; ++k) delays_.delays(points[i + k], d[k]);
    float acc[4] = {0.0f, 0.0f, 0.0f, 0.0f};
    for (int q = 0; q < num_pairs_; ++q) {
      const float* u = current_ + static_cast<std::size_t>(q) * row_;
      for (int k = 0; k < 4; ++k) {
        const double pos = lag_position(d[k], q);
        const int i0 = clamped_index(pos, row_ - 2);
        const float f = static_cast<float>(std::clamp(pos - i0, 0.0, 1.0));
        acc[k] += u[i0] + f * (u[i0 + 1] - u[i0]);
      }
    }
    for (int k = 0; k < 4; ++k) out[i + k] = scale_ > 0 ? static_cast<float>(acc[k] / scale_) : 0.0f;
  }
  for (; i < n; ++i) out[i] = energy_at(points[i]);
}

float srp_frequency::correlation_at(std::size_t q, float tau) const noexcept {
  const double pos = (tau + max_lag_) * up_;
  const int i0 = clamped_index(pos, row_ - 2);
  const float f = static_cast<float>(pos - i0);
  const float* u = current_ + q * static_cast<std::size_t>(row_);
  const double scale = scale_;
  return scale > 0 ? static_cast<float>((u[i0] + f * (u[i0 + 1] - u[i0])) / scale) : 0.0f;
}

srp_time::srp_time(const settings& s, const sphere_grid& grid)
    : num_channels_(s.num_channels),
      frame_samples_(s.frame_samples),
      weighting_(s),
      ifft_(static_cast<std::size_t>(s.frame_samples), static_cast<std::size_t>(s.num_channels) * phases),
      sum_(static_cast<std::size_t>(s.frame_samples)),
      num_points_(grid.num_points()),
      delays_(s) {
  shift_.resize(num_points_ * num_channels_);
  phase_.resize(num_points_ * num_channels_);
  for (std::size_t p = 0; p < num_points_; ++p)
    advances(grid.points()[p], &shift_[p * num_channels_], &phase_[p * num_channels_]);
}

void srp_time::advances(vec3 point, std::int32_t* shift, std::uint8_t* phase) const noexcept {
  // Each channel is advanced by its delay beyond the earliest one, in whole samples and 1/8 sample phases.
  double d[delay_model::max_mics];
  delays_.delays(point, d);
  const auto m = static_cast<int>(delays_.num_mics());
  double first = 1e300;
  for (int i = 0; i < m; ++i) first = std::min(first, d[i]);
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
  for (int i = 0; i < n; ++i)
    energy += static_cast<double>(sum_[static_cast<std::size_t>(i)]) * sum_[static_cast<std::size_t>(i)];
  return energy_scale_ > 0 ? static_cast<float>((energy - self) / (2.0 * energy_scale_)) : 0.0f;
}

float srp_time::energy_at(vec3 point) const noexcept {
  std::int32_t shift[delay_model::max_mics];
  std::uint8_t phase[delay_model::max_mics];
  advances(point, shift, phase);
  return energy_from(shift, phase);
}

}  // namespace earshot
