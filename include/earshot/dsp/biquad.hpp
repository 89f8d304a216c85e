// SPDX-License-Identifier: MIT
// Second-order IIR sections (biquads): the design of Butterworth-type low- and high-pass sections by the bilinear
// transform with a pre-warped corner, and the filter itself in transposed direct form II with double-precision
// state. One design serves the simulator (room responses' high-pass, the fan's low-pass, the speech-like signal's
// fricative filters: sim/) and the real-time JACK pass-through band-pass (dsp/iir_bandpass.hpp).
// Analog prototype H(s) = 1 / (s^2 + s / q + 1) (low-pass) or s^2 / (s^2 + s / q + 1) (high-pass), corner at
// corner_hz; with k = tan(pi corner_hz / fs) the digital section is
//   low:  b = k^2 (1, 2, 1) / d,  high: b = (1, -2, 1) / d,  a1 = 2 (k^2 - 1) / d,  a2 = (1 - k / q + k^2) / d,
//   d = 1 + k / q + k^2,
// which equals the RBJ cookbook's forms in exact arithmetic (tan is better conditioned than 1 - cos at low
// corners). q = 1/sqrt(2) gives the 2nd-order Butterworth section; a 2N-th order Butterworth filter is N
// sections with q_k = 1 / (2 cos(pi (2k - 1) / (4N))).
// Everything here is noexcept and allocation-free: real-time safe.
#pragma once

#include <cmath>
#include <complex>
#include <cstddef>
#include <numbers>

namespace earshot {

/// Coefficients of one section, normalised so that a0 = 1.
struct biquad_coefficients {
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;

  /// |H| at freq_hz for sample rate fs.
  double magnitude_at(double freq_hz, double fs) const noexcept {
    const std::complex<double> z1 = std::polar(1.0, -2.0 * std::numbers::pi * freq_hz / fs);  // z^-1
    return std::abs((b0 + b1 * z1 + b2 * z1 * z1) / (1.0 + a1 * z1 + a2 * z1 * z1));
  }
};

inline constexpr double butterworth2_q = 0.70710678118654752440;  // 1 / sqrt(2)

enum class biquad_kind { low_pass, high_pass };

/// A low- or high-pass section with quality factor q, corner pre-warped (bilinear transform), as above.
inline biquad_coefficients design_biquad(biquad_kind kind, double corner_hz, double fs,
                                         double q = butterworth2_q) noexcept {
  const double k = std::tan(std::numbers::pi * corner_hz / fs);
  const double norm = 1.0 / (1.0 + k / q + k * k);
  biquad_coefficients c;
  if (kind == biquad_kind::high_pass) {
    c.b0 = norm;
    c.b1 = -2.0 * norm;
  } else {
    c.b0 = k * k * norm;
    c.b1 = 2.0 * c.b0;
  }
  c.b2 = c.b0;
  c.a1 = 2.0 * (k * k - 1.0) * norm;
  c.a2 = (1.0 - k / q + k * k) * norm;
  return c;
}

/// One sample through a section in transposed direct form II; s1, s2 are its state.
inline double biquad_step(const biquad_coefficients& c, double x, double& s1, double& s2) noexcept {
  const double y = c.b0 * x + s1;
  s1 = c.b1 * x - c.a1 * y + s2;
  s2 = c.b2 * x - c.a2 * y;
  return y;
}

/// A single section with its own state (for one channel).
class biquad_filter {
 public:
  biquad_filter() = default;
  explicit biquad_filter(const biquad_coefficients& c) noexcept : c_(c) {}
  /// New coefficients; the state is kept (a filter whose corner glides keeps its signal continuous).
  void set(const biquad_coefficients& c) noexcept { c_ = c; }
  void reset() noexcept { s1_ = s2_ = 0.0; }
  double step(double x) noexcept { return biquad_step(c_, x, s1_, s2_); }
  /// Filters n samples in place.
  template <class T>
  void process(T* x, std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i) x[i] = static_cast<T>(step(static_cast<double>(x[i])));
  }
  const biquad_coefficients& coefficients() const noexcept { return c_; }

 private:
  biquad_coefficients c_{};
  double s1_ = 0.0, s2_ = 0.0;
};

}  // namespace earshot
