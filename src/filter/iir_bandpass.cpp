// SPDX-License-Identifier: MIT
#include "earshot/filter/iir_bandpass.hpp"

#include <cmath>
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
  // Bilinear-transform sections with the corner pre-warped (dsp/biquad.hpp).
  auto add = [&](double corner_hz, double q, bool high) {
    sections_.push_back(
        design_biquad(high ? biquad_kind::high_pass : biquad_kind::low_pass, corner_hz, sample_rate_hz, q));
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
    for (std::size_t k = 0; k < num; ++k) x = biquad_step(sections_[k], x, st[2 * k], st[2 * k + 1]);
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
  double h = 1.0;
  for (const auto& b : sections_) h *= b.magnitude_at(freq_hz, sample_rate_hz_);
  return h;
}

}  // namespace earshot
