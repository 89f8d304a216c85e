// SPDX-License-Identifier: MIT
// Helpers shared by the tests: configs from the repo, exact point-source frames (circular fractional delays by
// FFT phase shifts: exact for the middle of a long periodic signal), and running the earshot program.
#pragma once

#include <unistd.h>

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
      const float v =
          inv.output()[static_cast<std::size_t>(m) * n + offset + static_cast<std::size_t>(i)] / static_cast<float>(n);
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

#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "earshot/sim/scene.hpp"

namespace earshot::test {

/// A fresh temporary directory for one test.
inline std::string temp_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("earshot-test-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

inline void write_file(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
}

inline std::string earshot_cmd() { return std::string(EARSHOT_BINARY); }

/// `seconds` of white noise from azimuth 30, elevation 10, 2 m, rendered by the simulator for roman.conf's array
/// (6 channels at 48 kHz), interleaved.
inline std::vector<float> one_source_noise(double seconds) {
  const settings s = config("roman.conf");
  sim::scene sc;
  sc.duration_s = seconds;
  sim::source_spec src;
  src.positions.push_back({0, from_spherical_deg(30, 10, 2)});
  sc.sources.push_back(src);
  return sim::render(sc, s).interleaved;
}

/// Every line of a JSON Lines file, parsed.
inline std::vector<nlohmann::json> read_lines(const std::string& path) {
  std::ifstream in(path);
  std::vector<nlohmann::json> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

inline std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

/// A copy of configs/NAME in dir with filter.noise_reduction set (on is the default); returns its path.
inline std::string config_with_noise_reduction(const std::string& dir, const std::string& name, bool on) {
  std::string text = read_text(source_path("configs/" + name));
  const auto at = text.find("noise_reduction:");
  if (at != std::string::npos) {
    const auto end = text.find('\n', at);
    text.replace(at, end - at, std::string("noise_reduction: ") + (on ? "on" : "off"));
  } else {
    text += std::string("\nfilter{\n  noise_reduction: ") + (on ? "on" : "off") + "\n}\n";
  }
  const std::string path = dir + "/" + name + (on ? ".nr" : ".plain");
  write_file(path, text);
  return path;
}

/// simulate + run + eval --json through the real program; returns the eval report.
inline nlohmann::json simulate_run_eval(const std::string& dir, const std::string& config_path,
                                        const std::string& scene_text, const std::string& eval_flags = "",
                                        const std::string& run_flags = "") {
  write_file(dir + "/scene.scene", scene_text);
  const std::string e = earshot_cmd();
  std::string out;
  if (run_command(e + " simulate --config " + config_path + " --scene " + dir + "/scene.scene --output " + dir +
                      "/in.wav --truth " + dir + "/truth.json 2>&1",
                  &out) != 0)
    throw std::runtime_error("simulate failed: " + out);
  if (run_command(e + " run --config " + config_path + " --input " + dir + "/in.wav --output " + dir + "/out.jsonl " +
                      run_flags + " 2>&1",
                  &out) != 0)
    throw std::runtime_error("run failed: " + out);
  if (run_command(e + " eval --json --truth " + dir + "/truth.json --estimates " + dir + "/out.jsonl --config " +
                      config_path + " " + eval_flags,
                  &out) != 0)
    throw std::runtime_error("eval failed: " + out);
  return nlohmann::json::parse(out);
}

/// A scene text with one source hopping through the given positions (azimuth, elevation, distance).
inline std::string hopping_scene(const std::string& signal, const std::vector<vec3>& aed, double hop_s, double snr_db,
                                 std::uint64_t seed) {
  std::string s = "scene{\n  duration: " + std::to_string(hop_s * static_cast<double>(aed.size())) +
                  "\n  seed: " + std::to_string(seed) + "\n  snr_db: " + std::to_string(snr_db) +
                  "\n  source_1{\n    signal: " + signal + "\n    motion: hop\n    hop_s: " + std::to_string(hop_s) +
                  "\n";
  for (std::size_t i = 0; i < aed.size(); ++i)
    s += "    position_" + std::to_string(i + 1) + "{ azimuth: " + std::to_string(aed[i].x) +
         " elevation: " + std::to_string(aed[i].y) + " distance: " + std::to_string(aed[i].z) + " }\n";
  return s + "  }\n}\n";
}

/// Seeded random (azimuth, elevation, distance) triples.
inline std::vector<vec3> random_directions(std::size_t count, double el_lo, double el_hi, double d_lo, double d_hi,
                                           std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> az(-180, 180), el(el_lo, el_hi), d(d_lo, d_hi);
  std::vector<vec3> v;
  for (std::size_t i = 0; i < count; ++i) {
    const double a = az(rng), e = el(rng), r = d(rng);
    v.push_back({a, e, r});
  }
  return v;
}

}  // namespace earshot::test
