// SPDX-License-Identifier: MIT
// Internal to the simulator: the Kaiser-windowed sinc table shared by the direct-path renderer and the image
// method, and the room's reflections and diffuse noise (room.cpp). Not real-time code.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <vector>

#include "earshot/sim/scene.hpp"

namespace earshot::sim::detail {

constexpr int half_taps = 24;
constexpr int num_taps = 2 * half_taps;
constexpr int num_phases = 1024;     // table resolution; coefficients are linearly interpolated between phases
constexpr double kaiser_beta = 8.0;  // about 80 dB stop band; flat to well above 0.4 fs with 48 taps

inline double bessel_i0(double x) {
  double sum = 1.0, term = 1.0;
  const double q = x * x / 4.0;
  for (int k = 1; k < 200; ++k) {
    term *= q / (static_cast<double>(k) * k);
    sum += term;
    if (term < sum * 1e-17) break;
  }
  return sum;
}

/// Rows of the fractional-delay filter: row p holds h(p / num_phases + half_taps - 1 - m) for tap m, where h is
/// the Kaiser-windowed sinc over [-half_taps, half_taps]; each row sums to 1 (exact DC gain).
class sinc_table {
 public:
  sinc_table() : rows_(static_cast<std::size_t>(num_phases + 1) * num_taps) {
    const double i0_beta = bessel_i0(kaiser_beta);
    for (int p = 0; p <= num_phases; ++p) {
      const double f = static_cast<double>(p) / num_phases;
      double sum = 0.0;
      std::array<double, num_taps> h{};
      for (int m = 0; m < num_taps; ++m) {
        const double u = f + half_taps - 1 - m;
        const double sinc = u == 0.0 ? 1.0 : std::sin(std::numbers::pi * u) / (std::numbers::pi * u);
        const double z = u / half_taps;
        const double w = std::abs(z) >= 1.0 ? 0.0 : bessel_i0(kaiser_beta * std::sqrt(1.0 - z * z)) / i0_beta;
        h[static_cast<std::size_t>(m)] = sinc * w;
        sum += sinc * w;
      }
      for (int m = 0; m < num_taps; ++m)
        rows_[static_cast<std::size_t>(p * num_taps + m)] = static_cast<float>(h[static_cast<std::size_t>(m)] / sum);
    }
  }
  const float* row(int p) const { return rows_.data() + static_cast<std::size_t>(p) * num_taps; }

 private:
  std::vector<float> rows_;
};

inline const sinc_table& table() {
  static const sinc_table t;
  return t;
}

/// Adds amplitude * h(n - delay) to out[n] for the 48 taps around `delay` (samples), skipping taps outside out.
inline void add_fractional_impulse(std::vector<float>& out, double delay, double amplitude) {
  const double whole = std::floor(delay);
  const double f = delay - whole;
  const double fp = f * num_phases;
  const int p0 = fp >= num_phases ? num_phases - 1 : static_cast<int>(fp);
  const float a = static_cast<float>(fp - p0);
  const float* r0 = table().row(p0);
  const float* r1 = table().row(p0 + 1);
  const long first = static_cast<long>(whole) - (half_taps - 1);
  const long size = static_cast<long>(out.size());
  for (int m = 0; m < num_taps; ++m) {
    const long n = first + m;
    if (n < 0 || n >= size) continue;
    out[static_cast<std::size_t>(n)] += static_cast<float>(amplitude * (r0[m] + a * (r1[m] - r0[m])));
  }
}

/// Adds the reflections (order >= 1) of one source in the scene's room to `out` (per microphone, num_frames
/// samples). `emission` is the source's signal on the scene time line, zero outside [begin, end).
void add_reflections(const scene& sc, const source_spec& src, const std::vector<float>& emission, std::size_t begin,
                     std::size_t end, const std::vector<vec3>& mics, double fs, double c,
                     std::vector<std::vector<float>>& out);

/// The diffuse noise field (docs/scene.md "Diffuse noise") for the microphones, unscaled (about unit power).
std::vector<std::vector<float>> diffuse_noise(const scene& sc, const std::vector<vec3>& mics, double fs, double c,
                                              std::size_t num_frames);

}  // namespace earshot::sim::detail
