// SPDX-License-Identifier: MIT
// Helpers shared by the tests: configs from the repo, exact point-source frames (circular fractional delays by
// FFT phase shifts: exact for the middle of a long periodic signal), and running the earshot program.
#pragma once

#include <cmath>
#include <complex>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/dsp/fft.hpp"

namespace earshot::test {

inline std::string source_path(const std::string& rel) { return std::string(EARSHOT_SOURCE_DIR) + "/" + rel; }
inline settings config(const std::string& name) { return load_settings(source_path("configs/" + name)); }

/// One frame (planar) of white noise from `pos` (array frame), delays exact, 1/r attenuation, plus
/// independent white sensor noise at `snr_db` (per microphone, relative to the mean source power).
inline audio_frame point_source_frame(const settings& s, vec3 pos, std::uint64_t seed, double snr_db = 60.0,
                                      double gain = 1.0) {
  const std::size_t n = static_cast<std::size_t>(s.frame_samples) * 4;
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> normal;
  real_fft fwd(n, 1);
  for (std::size_t i = 0; i < n; ++i) fwd.input()[i] = normal(rng);
  fwd.execute();
  const auto mics = s.mics_array_frame();
  const int m_count = static_cast<int>(mics.size());
  inverse_real_fft inv(n, static_cast<std::size_t>(m_count));
  const std::size_t bins = n / 2 + 1;
  for (int m = 0; m < m_count; ++m) {
    const double r = norm(pos - mics[static_cast<std::size_t>(m)]);
    const double tau = r / s.speed_of_sound_m_s * s.sample_rate_hz;
    for (std::size_t k = 0; k < bins; ++k) {
      const double a = -2.0 * std::numbers::pi * static_cast<double>(k) * tau / static_cast<double>(n);
      inv.input()[static_cast<std::size_t>(m) * bins + k] =
          fwd.output()[k] * cfloat(static_cast<float>(std::cos(a) / r), static_cast<float>(std::sin(a) / r));
    }
  }
  inv.execute();
  audio_frame f(m_count, s.frame_samples);
  double power = 0;
  const std::size_t offset = n / 2;
  for (int m = 0; m < m_count; ++m)
    for (int i = 0; i < s.frame_samples; ++i) {
      const float v = inv.output()[static_cast<std::size_t>(m) * n + offset + static_cast<std::size_t>(i)] / static_cast<float>(n);
      f.channel(m)[i] = v;
      power += static_cast<double>(v) * v;
    }
  power /= static_cast<double>(m_count) * s.frame_samples;
  const double noise_rms = std::sqrt(power / std::pow(10.0, snr_db / 10.0));
  for (auto& v : f.samples) v = static_cast<float>(gain * (v + noise_rms * normal(rng)));
  return f;
}

/// Pearson correlation of two equally long vectors.
inline double correlation(const std::vector<float>& a, const std::vector<float>& b) {
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= static_cast<double>(a.size());
  mb /= static_cast<double>(b.size());
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

/// Runs a shell command, returns its exit status, stdout in `out` (stderr is kept apart unless redirected).
inline int run_command(const std::string& cmd, std::string* out = nullptr) {
  std::FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  std::string text;
  std::size_t got;
  while ((got = std::fread(buf, 1, sizeof buf, p)) > 0) text.append(buf, got);
  const int status = pclose(p);
  if (out) *out = text;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace earshot::test
