// SPDX-License-Identifier: MIT
#include "earshot/dsp/iir_bandpass.hpp"

#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>

namespace earshot {

namespace {

// Q of the two biquads of a 4th-order Butterworth filter: 1 / (2 cos(pi (2k - 1) / 8)), k = 1, 2.
constexpr double butterworth4_q[2] = {0.54119610014619701, 1.3065629648763766};
// Below this a state counts as decayed (about -600 dB re full scale).
constexpr double tiny = 1e-30;

}  // namespace

iir_bandpass::iir_bandpass(double low_hz, double high_hz, double sample_rate_hz, int num_channels)
    : num_channels_(num_channels), sample_rate_hz_(sample_rate_hz) {
  if (num_channels <= 0) throw std::invalid_argument("iir_bandpass: num_channels must be > 0");
  if (!(sample_rate_hz > 0)) throw std::invalid_argument("iir_bandpass: sample rate must be > 0");
  const bool use_high_pass = low_hz > 0;
  const bool use_low_pass = high_hz < 0.49 * sample_rate_hz;
  if (use_high_pass && use_low_pass && !(low_hz < high_hz))
    throw std::invalid_argument("iir_bandpass: band_low_hz must be below band_high_hz");
  if (use_high_pass && !(low_hz < 0.49 * sample_rate_hz))
    throw std::invalid_argument("iir_bandpass: band_low_hz must be below the Nyquist frequency");
  // RBJ cookbook biquads (bilinear transform of the analog prototype with the corner pre-warped).
  auto add = [&](double corner_hz, double q, bool high) {
    const double w0 = 2.0 * std::numbers::pi * corner_hz / sample_rate_hz;
    const double cw = std::cos(w0), alpha = std::sin(w0) / (2.0 * q);
    const double a0 = 1.0 + alpha;
    biquad b{};
    if (high) {
      b.b0 = (1.0 + cw) / 2.0 / a0;
      b.b1 = -(1.0 + cw) / a0;
    } else {
      b.b0 = (1.0 - cw) / 2.0 / a0;
      b.b1 = (1.0 - cw) / a0;
    }
    b.b2 = b.b0;
    b.a1 = -2.0 * cw / a0;
    b.a2 = (1.0 - alpha) / a0;
    sections_.push_back(b);
  };
  if (use_high_pass)
    for (double q : butterworth4_q) add(low_hz, q, true);
  if (use_low_pass)
    for (double q : butterworth4_q) add(high_hz, q, false);
  state_.assign(static_cast<std::size_t>(num_channels) * sections_.size() * 2, 0.0);
}

void iir_bandpass::process(int channel, const float* in, float* out, std::size_t n) noexcept {
  const std::size_t num = sections_.size();
  double* st = state_.data() + static_cast<std::size_t>(channel) * num * 2;
  if (num == 0) {
    if (out != in)
      for (std::size_t i = 0; i < n; ++i) out[i] = in[i];
    return;
  }
  for (std::size_t i = 0; i < n; ++i) {
    double x = static_cast<double>(in[i]);
    for (std::size_t k = 0; k < num; ++k) {
      const biquad& b = sections_[k];
      double& s1 = st[2 * k];
      double& s2 = st[2 * k + 1];
      const double y = b.b0 * x + s1;
      s1 = b.b1 * x - b.a1 * y + s2;
      s2 = b.b2 * x - b.a2 * y;
      x = y;
    }
    // In silence the state decays towards subnormal numbers, which are slow: once every state of the channel is
    // negligible, clear them all (checked per sample, so the output stays independent of how the input is cut
    // into blocks; clearing them together, not one by one, cannot start a limit cycle).
    if (std::abs(x) < tiny) {
      bool negligible = true;
      for (std::size_t k = 0; k < 2 * num; ++k) negligible = negligible && std::abs(st[k]) < tiny;
      if (negligible)
        for (std::size_t k = 0; k < 2 * num; ++k) st[k] = 0.0;
    }
    out[i] = static_cast<float>(x);
  }
}

void iir_bandpass::reset() noexcept {
  for (double& v : state_) v = 0.0;
}

double iir_bandpass::magnitude_at(double freq_hz) const noexcept {
  const std::complex<double> z1 = std::polar(1.0, -2.0 * std::numbers::pi * freq_hz / sample_rate_hz_);  // z^-1
  std::complex<double> h = 1.0;
  for (const biquad& b : sections_) h *= (b.b0 + b.b1 * z1 + b.b2 * z1 * z1) / (1.0 + b.a1 * z1 + b.a2 * z1 * z1);
  return std::abs(h);
}

}  // namespace earshot
