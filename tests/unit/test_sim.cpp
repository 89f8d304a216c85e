// SPDX-License-Identifier: MIT
// The simulator (sim/scene.hpp): fractional delays and 1/r against geometry, seeded repeatability, sensor-noise
// SNR, hop and path motion, start/stop silence, the speech-like signal, scene-file errors, audio files.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "earshot/config/tree.hpp"
#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"

namespace {

using namespace earshot;
using namespace earshot::sim;

constexpr double fs = 48000.0;
constexpr double c_m_s = 343.0;

settings make_settings(const std::vector<vec3>& mics) {
  settings s;
  s.num_channels = static_cast<int>(mics.size());
  s.mic_positions_m = mics;
  s.origin_is_centroid = false;  // positions as given are the array frame
  s.sample_rate_hz = fs;
  s.speed_of_sound_m_s = c_m_s;
  return s;
}

source_spec fixed_source(signal_kind kind, vec3 p) {
  source_spec src;
  src.signal = kind;
  src.positions = {{0.0, p}};
  return src;
}

scene one_source_scene(const source_spec& src, double duration_s, double snr_db = INFINITY) {
  scene sc;
  sc.duration_s = duration_s;
  sc.seed = 11;
  sc.snr_db = snr_db;
  sc.sources = {src};
  return sc;
}

std::vector<float> channel(const rendering& r, int m) {
  const auto nc = static_cast<std::size_t>(r.num_channels);
  std::vector<float> x(r.interleaved.size() / nc);
  for (std::size_t n = 0; n < x.size(); ++n) x[n] = r.interleaved[n * nc + static_cast<std::size_t>(m)];
  return x;
}

double rms(const std::vector<float>& x, double t0_s, double t1_s) {
  const auto n0 = static_cast<std::size_t>(t0_s * fs), n1 = std::min(x.size(), static_cast<std::size_t>(t1_s * fs));
  double sum = 0.0;
  for (std::size_t n = n0; n < n1; ++n) sum += static_cast<double>(x[n]) * x[n];
  return std::sqrt(sum / static_cast<double>(n1 - n0));
}

/// Hann-windowed DFT of x[n0, n1) at freq_hz (phase referred to sample 0).
std::complex<double> dft_at(const std::vector<float>& x, double freq_hz, std::size_t n0, std::size_t n1) {
  const double w = 2.0 * std::numbers::pi * freq_hz / fs;
  std::complex<double> acc = 0.0;
  const std::complex<double> step = std::polar(1.0, -w);
  std::complex<double> rot = std::polar(1.0, -w * static_cast<double>(n0));
  const double len = static_cast<double>(n1 - n0);
  for (std::size_t n = n0; n < n1; ++n) {
    const double hann = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * (static_cast<double>(n - n0) + 0.5) / len);
    acc += hann * static_cast<double>(x[n]) * rot;
    rot *= step;
    if ((n & 1023) == 0) rot /= std::abs(rot);
  }
  return acc;
}

double wrap_pi(double a) { return std::remainder(a, 2.0 * std::numbers::pi); }

const vec3 mic_a{0.05, 0.0, 0.0}, mic_b{-0.07, 0.03, 0.01};
const vec3 source_p{1.3, 0.7, 0.4};

double geometric_tdoa_samples(vec3 src, vec3 a, vec3 b) { return fs * (norm(src - b) - norm(src - a)) / c_m_s; }

}  // namespace

TEST(sim, tone_delay_and_gain_match_geometry_up_to_0_4_fs) {
  const auto st = make_settings({mic_a, mic_b});
  const double tdoa = geometric_tdoa_samples(source_p, mic_a, mic_b);
  ASSERT_GT(std::abs(tdoa - std::round(tdoa)), 0.05);  // a fractional delay, not an integer one
  for (double f : {500.0, 3000.0, 11000.0, 0.4 * fs}) {
    auto src = fixed_source(signal_kind::tone, source_p);
    src.tone_hz = f;
    const auto r = render(one_source_scene(src, 0.5), st);
    const auto a = channel(r, 0), b = channel(r, 1);
    const auto n0 = static_cast<std::size_t>(0.1 * fs), n1 = static_cast<std::size_t>(0.4 * fs);
    const auto xa = dft_at(a, f, n0, n1), xb = dft_at(b, f, n0, n1);
    const double w = 2.0 * std::numbers::pi * f / fs;
    // b lags a by tdoa samples: arg(xa) - arg(xb) = w * tdoa (mod 2 pi).
    const double err_samples = wrap_pi(std::arg(xa) - std::arg(xb) - w * tdoa) / w;
    EXPECT_LT(std::abs(err_samples), 0.02) << "at " << f << " Hz";
    const double gain_ratio = std::abs(xb) / std::abs(xa);
    const double expected = norm(source_p - mic_a) / norm(source_p - mic_b);
    EXPECT_NEAR(gain_ratio / expected, 1.0, 0.005) << "at " << f << " Hz";
    // Absolute level: a unit-RMS tone at 1 m has amplitude sqrt(2) / r.
    EXPECT_NEAR(rms(a, 0.1, 0.4) * norm(source_p - mic_a), 1.0, 0.01) << "at " << f << " Hz";
  }
}

TEST(sim, broadband_delay_matches_geometric_tdoa) {
  const auto st = make_settings({mic_a, mic_b});
  const double tdoa = geometric_tdoa_samples(source_p, mic_a, mic_b);
  const auto r = render(one_source_scene(fixed_source(signal_kind::white, source_p), 1.0), st);
  const auto a = channel(r, 0), b = channel(r, 1);

  // Integer lag of the cross-correlation peak.
  long best_lag = 0;
  double best = -1e300;
  for (long lag = -40; lag <= 40; ++lag) {
    double sum = 0.0;
    for (std::size_t n = 1000; n + 1000 < a.size(); ++n)
      sum += static_cast<double>(a[n]) * b[static_cast<std::size_t>(static_cast<long>(n) + lag)];
    if (sum > best) {
      best = sum;
      best_lag = lag;
    }
  }
  EXPECT_LE(std::abs(static_cast<double>(best_lag) - tdoa), 0.5 + 1e-9);

  // Fractional part from the cross-spectrum phase slope over 200 Hz .. 0.4 fs (least squares through the origin).
  const auto n0 = static_cast<std::size_t>(0.1 * fs), n1 = static_cast<std::size_t>(0.9 * fs);
  double num = 0.0, den = 0.0, worst = 0.0;
  for (double f = 200.0; f <= 0.4 * fs + 1e-9; f += 200.0) {
    const double w = 2.0 * std::numbers::pi * f / fs;
    const double residual = wrap_pi(std::arg(dft_at(a, f, n0, n1) * std::conj(dft_at(b, f, n0, n1))) - w * tdoa);
    num += w * residual;
    den += w * w;
    worst = std::max(worst, std::abs(residual / w));
  }
  EXPECT_LT(std::abs(num / den), 0.02);  // samples
  EXPECT_LT(worst, 0.1);
}

TEST(sim, amplitude_follows_inverse_distance_and_level) {
  const auto st = make_settings({{0.5, 0.0, 0.0}, {-0.5, 0.0, 0.0}});
  auto src = fixed_source(signal_kind::pink, {1.0, 0.0, 0.0});  // 0.5 m and 1.5 m from the microphones
  const auto r = render(one_source_scene(src, 2.0), st);
  const double near_rms = rms(channel(r, 0), 0.05, 1.95), far_rms = rms(channel(r, 1), 0.05, 1.95);
  EXPECT_NEAR(near_rms / far_rms, 3.0, 0.03);
  EXPECT_NEAR(near_rms, 2.0, 0.06);  // unit RMS at 1 m
  src.level_db = -6.0;
  const auto quieter = render(one_source_scene(src, 2.0), st);
  EXPECT_NEAR(rms(channel(quieter, 0), 0.05, 1.95) / near_rms, std::pow(10.0, -6.0 / 20.0), 1e-3);
}

TEST(sim, render_repeats_exactly_with_the_same_seed) {
  const auto st = make_settings({mic_a, mic_b, {0.0, 0.0, 0.08}});
  scene sc = one_source_scene(fixed_source(signal_kind::speech, source_p), 2.0, 20.0);
  auto second = fixed_source(signal_kind::pink, {-1.0, 1.0, 0.0});
  second.id = 2;
  sc.sources.push_back(second);
  const auto a = render(sc, st), b = render(sc, st);
  EXPECT_EQ(a.interleaved, b.interleaved);
  EXPECT_EQ(a.truth, b.truth);
  sc.seed += 1;
  const auto other = render(sc, st);
  ASSERT_EQ(other.interleaved.size(), a.interleaved.size());
  EXPECT_NE(other.interleaved, a.interleaved);
  // Not just the noise: the signals differ too.
  sc.snr_db = INFINITY;
  const auto clean_other = render(sc, st);
  sc.seed -= 1;
  const auto clean_a = render(sc, st);
  EXPECT_NE(clean_other.interleaved, clean_a.interleaved);
}

TEST(sim, sensor_noise_has_the_requested_snr_and_is_independent_per_microphone) {
  const auto st = make_settings({mic_a, mic_b, {0.0, 0.0, 0.08}});
  for (double snr : {20.0, 0.0}) {
    const scene noisy = one_source_scene(fixed_source(signal_kind::speech, source_p), 6.0, snr);
    scene clean_scene = noisy;
    clean_scene.snr_db = INFINITY;
    const auto r = render(noisy, st), clean = render(clean_scene, st);
    ASSERT_EQ(r.interleaved.size(), clean.interleaved.size());
    const auto& active = r.truth["sources"][0]["active"];
    ASSERT_GT(active.size(), 1u);
    std::vector<char> mask(r.interleaved.size() / 3, 0);
    for (const auto& iv : active)
      for (auto n = static_cast<std::size_t>(iv[0].get<double>() * fs);
           n < std::min(mask.size(), static_cast<std::size_t>(iv[1].get<double>() * fs)); ++n)
        mask[n] = 1;
    double signal_power = 0.0, noise_power = 0.0;
    std::size_t signal_count = 0;
    std::vector<double> noise_per_mic(3, 0.0);
    double cross01 = 0.0;
    for (std::size_t n = 0; n < mask.size(); ++n) {
      for (std::size_t m = 0; m < 3; ++m) {
        const double s = clean.interleaved[n * 3 + m];
        const double e = r.interleaved[n * 3 + m] - s;
        if (mask[n]) signal_power += s * s;
        noise_power += e * e;
        noise_per_mic[m] += e * e;
      }
      cross01 += (r.interleaved[n * 3] - clean.interleaved[n * 3]) *
                 static_cast<double>(r.interleaved[n * 3 + 1] - clean.interleaved[n * 3 + 1]);
      if (mask[n]) ++signal_count;
    }
    const double measured_snr = 10.0 * std::log10((signal_power / static_cast<double>(signal_count * 3)) /
                                                  (noise_power / static_cast<double>(mask.size() * 3)));
    EXPECT_NEAR(measured_snr, snr, 0.5);
    EXPECT_NEAR(noise_per_mic[1] / noise_per_mic[0], 1.0, 0.05);
    EXPECT_LT(std::abs(cross01) / std::sqrt(noise_per_mic[0] * noise_per_mic[1]), 0.02);
  }
}

TEST(sim, hop_places_the_source_at_each_position_in_turn) {
  const std::vector<vec3> positions{{1.0, 0.0, 0.0}, {0.0, 2.0, 0.0}, {-0.5, -0.5, 0.3}};
  source_spec src;
  src.signal = signal_kind::pink;  // white would lose a little of its top band (> 0.45 fs) to fractional delays
  src.motion = motion_kind::hop;
  src.hop_s = 1.0;
  for (const auto& p : positions) src.positions.push_back({0.0, p});
  const vec3 m0{0.3, 0.0, 0.0}, m1{-0.3, 0.1, 0.0};
  const auto st = make_settings({m0, m1});
  const auto r = render(one_source_scene(src, 4.0), st);

  const auto& truth = r.truth["sources"][0];
  ASSERT_EQ(truth["changes"].size(), 3u);
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(truth["changes"][static_cast<std::size_t>(j)].get<double>(), j + 1.0, 1e-9);
  ASSERT_EQ(truth["positions"].size(), 401u);  // every 10 ms, 0 .. 4 s
  const auto& tp = truth["positions"];
  struct probe {
    std::size_t index;
    int position;
  };
  for (const auto& [index, position] : {probe{50, 0}, probe{100, 1}, probe{199, 1}, probe{250, 2}, probe{350, 0}}) {
    EXPECT_NEAR(tp[index]["t"].get<double>(), static_cast<double>(index) * 0.01, 1e-9);
    EXPECT_NEAR(tp[index]["x"].get<double>(), positions[static_cast<std::size_t>(position)].x, 1e-6);
    EXPECT_NEAR(tp[index]["y"].get<double>(), positions[static_cast<std::size_t>(position)].y, 1e-6);
    EXPECT_NEAR(tp[index]["z"].get<double>(), positions[static_cast<std::size_t>(position)].z, 1e-6);
  }
  // The sound follows: the level ratio between the microphones is the distance ratio of the current position.
  const auto a = channel(r, 0), b = channel(r, 1);
  for (int k = 0; k < 4; ++k) {
    const vec3 p = positions[static_cast<std::size_t>(k % 3)];
    const double expected = norm(p - m1) / norm(p - m0);
    EXPECT_NEAR(rms(a, k + 0.1, k + 0.9) / rms(b, k + 0.1, k + 0.9), expected, 0.02 * expected) << "segment " << k;
  }
}

TEST(sim, hop_crossfade_avoids_clicks) {
  source_spec src;
  src.signal = signal_kind::tone;
  src.tone_hz = 200.0;
  src.motion = motion_kind::hop;
  src.hop_s = 0.5;
  src.positions = {{0.0, {0.5, 0.0, 0.0}}, {0.0, {0.0, -0.9, 0.0}}};  // different distance and delay
  const auto r = render(one_source_scene(src, 1.0), make_settings({{0.0, 0.0, 0.0}}));
  const auto x = channel(r, 0);
  auto max_step = [&](double t0, double t1) {
    double worst = 0.0;
    for (auto n = static_cast<std::size_t>(t0 * fs); n + 1 < static_cast<std::size_t>(t1 * fs); ++n)
      worst = std::max(worst, static_cast<double>(std::abs(x[n + 1] - x[n])));
    return worst;
  };
  const double steady = max_step(0.1, 0.4);  // at the nearer position: the largest steady step
  EXPECT_GT(steady, 0.0);
  EXPECT_LT(max_step(0.49, 0.51), 1.5 * steady);
}

TEST(sim, path_interpolates_linearly_between_waypoints) {
  source_spec src;
  src.signal = signal_kind::tone;
  src.tone_hz = 1000.0;
  src.motion = motion_kind::path;
  src.positions = {{1.0, {2.0, 0.0, 0.0}}, {3.0, {0.5, 0.0, 0.0}}, {4.0, {0.5, 1.0, 0.0}}};
  EXPECT_NEAR(position_at(src, 0.5).x, 2.0, 1e-12);  // held before the first waypoint
  EXPECT_NEAR(position_at(src, 2.0).x, 1.25, 1e-12);
  EXPECT_NEAR(position_at(src, 3.5).y, 0.5, 1e-12);
  EXPECT_NEAR(position_at(src, 3.5).x, 0.5, 1e-12);
  EXPECT_NEAR(position_at(src, 4.5).y, 1.0, 1e-12);  // held after the last

  const auto r = render(one_source_scene(src, 4.5), make_settings({{0.0, 0.0, 0.0}}));
  const auto& truth = r.truth["sources"][0];
  EXPECT_TRUE(truth["changes"].empty());
  EXPECT_NEAR(truth["positions"][200]["x"].get<double>(), 1.25, 1e-6);  // t = 2.0
  EXPECT_NEAR(truth["positions"][150]["x"].get<double>(), 1.625, 1e-6);
  const auto x = channel(r, 0);
  for (double t : {1.5, 2.0, 2.5}) {
    const double dist = norm(position_at(src, t));
    EXPECT_NEAR(rms(x, t - 0.02, t + 0.02) * dist, 1.0, 0.02) << "t = " << t;
  }
}

TEST(sim, sources_are_silent_outside_start_and_stop) {
  auto src = fixed_source(signal_kind::tone, {1.0, 0.0, 0.0});
  src.start_s = 1.0;
  src.stop_s = 2.0;
  const auto r = render(one_source_scene(src, 3.0), make_settings({{0.0, 0.0, 0.0}}));
  const auto x = channel(r, 0);
  const double delay = fs * 1.0 / c_m_s;
  const auto arrive = static_cast<std::size_t>(1.0 * fs + delay);
  const auto leave = static_cast<std::size_t>(2.0 * fs + delay);
  for (std::size_t n = 0; n + 30 < arrive; ++n) ASSERT_EQ(x[n], 0.0f) << "sample " << n;
  for (std::size_t n = leave + 30; n < x.size(); ++n) ASSERT_EQ(x[n], 0.0f) << "sample " << n;
  EXPECT_NEAR(rms(x, 1.2, 1.8), 1.0, 0.01);
  double onset = 0.0;  // the 5 ms fade: the first 0.5 ms stays far below the amplitude sqrt(2)
  for (std::size_t n = arrive; n < arrive + static_cast<std::size_t>(0.0005 * fs); ++n)
    onset = std::max(onset, static_cast<double>(std::abs(x[n])));
  EXPECT_LT(onset, 0.1);
  const auto& active = r.truth["sources"][0]["active"];
  ASSERT_EQ(active.size(), 1u);
  EXPECT_DOUBLE_EQ(active[0][0].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(active[0][1].get<double>(), 2.0);
}

TEST(sim, speech_like_is_broadband_with_pauses) {
  const auto x = speech_like(static_cast<std::size_t>(10 * fs), fs, 5);
  EXPECT_EQ(x, speech_like(static_cast<std::size_t>(10 * fs), fs, 5));
  EXPECT_NE(x, speech_like(static_cast<std::size_t>(10 * fs), fs, 6));

  // Energy above 4 kHz and above 6 kHz, through windowed-sinc high-passes (255 taps).
  auto energy_above = [&](double cutoff_hz) {
    constexpr int half = 127;
    std::vector<double> h(2 * half + 1);
    for (int k = -half; k <= half; ++k) {
      const double wc = 2.0 * std::numbers::pi * cutoff_hz / fs;
      const double lowpass = k == 0 ? wc / std::numbers::pi : std::sin(wc * k) / (std::numbers::pi * k);
      const double window =
          0.42 + 0.5 * std::cos(std::numbers::pi * k / half) + 0.08 * std::cos(2 * std::numbers::pi * k / half);
      h[static_cast<std::size_t>(k + half)] = ((k == 0 ? 1.0 : 0.0) - lowpass) * window;
    }
    double high = 0.0, total = 0.0;
    for (std::size_t n = half; n + half < x.size(); ++n) {
      double y = 0.0;
      for (int k = -half; k <= half; ++k)
        y += h[static_cast<std::size_t>(k + half)] * x[n - static_cast<std::size_t>(k + half) + half];
      high += y * y;
      total += static_cast<double>(x[n]) * x[n];
    }
    return high / total;
  };
  EXPECT_GT(energy_above(4000.0), 0.01);   // above -20 dB
  EXPECT_GT(energy_above(6000.0), 0.005);  // fricatives reach well beyond 6 kHz
  EXPECT_LT(energy_above(4000.0), 0.25);   // but most energy is voiced, below 4 kHz

  const auto active = active_intervals(x, fs);
  ASSERT_GE(active.size(), 3u);
  double active_s = 0.0, longest_gap = 0.0;
  for (std::size_t i = 0; i < active.size(); ++i) {
    active_s += active[i].second - active[i].first;
    if (i > 0) longest_gap = std::max(longest_gap, active[i].first - active[i - 1].second);
  }
  EXPECT_GE(longest_gap, 0.25);
  EXPECT_GT(active_s, 4.0);
  EXPECT_LT(active_s, 9.0);
  // Unit RMS over the speech: close to 1 inside the active intervals.
  double sum = 0.0;
  std::size_t count = 0;
  for (const auto& [a, b] : active)
    for (auto n = static_cast<std::size_t>(a * fs); n < static_cast<std::size_t>(b * fs) && n < x.size(); ++n) {
      sum += static_cast<double>(x[n]) * x[n];
      ++count;
    }
  EXPECT_NEAR(std::sqrt(sum / static_cast<double>(count)), 1.0, 0.15);

  // In a rendering, the truth of a speech source is several intervals.
  const auto r =
      render(one_source_scene(fixed_source(signal_kind::speech, source_p), 6.0), make_settings({mic_a, mic_b}));
  EXPECT_GT(r.truth["sources"][0]["active"].size(), 1u);
}

TEST(sim, pink_noise_falls_3_db_per_octave) {
  const auto x = pink_noise(static_cast<std::size_t>(8 * fs), fs, 3);
  EXPECT_NEAR(rms(x, 0.0, 8.0), 1.0, 1e-3);
  // Power in an octave band is about the same for every octave: compare 250-500 Hz with 4-8 kHz.
  auto band_power = [&](double f0) {
    double p = 0.0;
    for (double f = f0; f < 2 * f0; f += f0 / 16)
      for (int block = 0; block < 8; ++block)
        p += std::norm(dft_at(x, f, static_cast<std::size_t>(block * fs), static_cast<std::size_t>((block + 1) * fs)));
    return p * f0;  // bins are spaced f0 / 16: scale to the band's width
  };
  const double ratio_db = 10.0 * std::log10(band_power(4000.0) / band_power(250.0));
  EXPECT_NEAR(ratio_db, 0.0, 2.0);
}

TEST(sim, scene_file_errors_name_line_key_and_suggestion) {
  const std::string text =
      "scene{\n"                                          // 1
      "  duration: 5\n"                                   // 2
      "  sed: 3\n"                                        // 3
      "  source_1{\n"                                     // 4
      "    sigal: speech\n"                               // 5
      "    position_1{ x: 1 y: 0 z: 0 }\n"                // 6
      "    position_2{ x: abc y: 0 z: 0 }\n"              // 7
      "    motion: hop\n"                                 // 8
      "  }\n"                                             // 9
      "  source_2{\n"                                     // 10
      "    signal: speeh\n"                               // 11
      "  }\n"                                             // 12
      "  source_3{\n"                                     // 13
      "    motion: path\n"                                // 14
      "    position_1{ t: 2 azimuth: 90 distance: 1 }\n"  // 15
      "    position_2{ t: 1 x: 1 y: 1 z: 0 }\n"           // 16
      "    position_3{ x: 1 y: 1 }\n"                     // 17
      "  }\n"                                             // 18
      "}\n";
  try {
    (void)scene_from_tree(config::parse_text(text, "bad.scene"), "bad.scene");
    FAIL() << "expected input_error";
  } catch (const input_error& e) {
    const auto& ps = e.problems();
    auto find = [&](const std::string& key_path) -> const diagnostic* {
      for (const auto& d : ps)
        if (d.key_path == key_path) return &d;
      return nullptr;
    };
    const diagnostic* d = find("scene.sed");
    ASSERT_NE(d, nullptr) << e.what();
    EXPECT_EQ(d->line, 3);
    EXPECT_EQ(d->file, "bad.scene");
    EXPECT_NE(d->message.find("did you mean 'seed'"), std::string::npos) << d->message;
    d = find("scene.source_1.sigal");
    ASSERT_NE(d, nullptr) << e.what();
    EXPECT_EQ(d->line, 5);
    EXPECT_GT(d->column, 0);
    EXPECT_NE(d->message.find("'signal'"), std::string::npos) << d->message;
    d = find("scene.source_1.position_2.x");
    ASSERT_NE(d, nullptr) << e.what();
    EXPECT_EQ(d->line, 7);
    EXPECT_EQ(d->value, "abc");
    EXPECT_NE(d->message.find("number"), std::string::npos) << d->message;
    d = find("scene.source_2.signal");
    ASSERT_NE(d, nullptr) << e.what();
    EXPECT_NE(d->message.find("'speech'"), std::string::npos) << d->message;
    d = find("scene.source_2.position_1");
    ASSERT_NE(d, nullptr) << e.what();
    EXPECT_NE(d->message.find("missing"), std::string::npos) << d->message;
    d = find("scene.source_3.position_2.t");
    ASSERT_NE(d, nullptr) << e.what();
    EXPECT_EQ(d->line, 16);
    EXPECT_NE(d->message.find("increase"), std::string::npos) << d->message;
    d = find("scene.source_3.position_3.z");
    ASSERT_NE(d, nullptr) << e.what();
    EXPECT_NE(d->message.find("missing"), std::string::npos) << d->message;
    // The message of the whole error names the place of each problem.
    EXPECT_NE(std::string(e.what()).find("bad.scene:7:"), std::string::npos) << e.what();
  }
}

TEST(sim, scene_file_values_are_read) {
  const std::string text = R"(
scene{
  duration: 4   # s
  seed: 99
  snr_db: off
  source_2{
    signal: tone
    tone_hz: 440
    level_db: -6
    motion: hop
    hop_s: 1.5
    start_s: 0.5
    stop_s: 3
    position_1{ azimuth: 90 elevation: 30 distance: 2 }
    position_2{ x: -1 y: 0.5 z: 0.25 }
  }
})";
  const scene sc = scene_from_tree(config::parse_text(text, "ok.scene"), "ok.scene");
  EXPECT_DOUBLE_EQ(sc.duration_s, 4.0);
  EXPECT_EQ(sc.seed, 99u);
  EXPECT_TRUE(std::isinf(sc.snr_db));
  ASSERT_EQ(sc.sources.size(), 1u);
  const auto& src = sc.sources[0];
  EXPECT_EQ(src.id, 2);
  EXPECT_EQ(src.signal, signal_kind::tone);
  EXPECT_DOUBLE_EQ(src.tone_hz, 440.0);
  EXPECT_DOUBLE_EQ(src.level_db, -6.0);
  EXPECT_EQ(src.motion, motion_kind::hop);
  EXPECT_DOUBLE_EQ(src.hop_s, 1.5);
  EXPECT_DOUBLE_EQ(src.start_s, 0.5);
  EXPECT_DOUBLE_EQ(src.stop_s, 3.0);
  ASSERT_EQ(src.positions.size(), 2u);
  EXPECT_NEAR(src.positions[0].position_m.x, 0.0, 1e-12);
  EXPECT_NEAR(src.positions[0].position_m.y, 2.0 * std::cos(std::numbers::pi / 6), 1e-12);
  EXPECT_NEAR(src.positions[0].position_m.z, 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(src.positions[1].position_m.x, -1.0);
  // Hops count from start_s.
  EXPECT_DOUBLE_EQ(position_at(src, 1.9).x, src.positions[0].position_m.x);
  EXPECT_DOUBLE_EQ(position_at(src, 2.1).x, -1.0);
  const auto r = render(sc, make_settings({mic_a, mic_b}));
  EXPECT_EQ(r.truth["sources"][0]["id"], 2);
  ASSERT_EQ(r.truth["sources"][0]["changes"].size(), 1u);
  EXPECT_DOUBLE_EQ(r.truth["sources"][0]["changes"][0].get<double>(), 2.0);
  EXPECT_TRUE(r.truth["snr_db"].is_null());
}

TEST(sim, file_signal_is_resolved_against_the_scene_folder_and_resampled) {
  const auto dir = std::filesystem::temp_directory_path() / ("earshot_test_sim_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  // A 16 kHz recording of a 1 kHz tone, 0.5 s of silence, then the tone again.
  const double file_fs = 16000.0;
  std::vector<float> rec(static_cast<std::size_t>(2.0 * file_fs), 0.0f);
  for (std::size_t n = 0; n < rec.size(); ++n)
    if (n < 8000 || n >= 16000)
      rec[n] = static_cast<float>(0.3 * std::sin(2.0 * std::numbers::pi * 1000.0 * n / file_fs));
  write_audio((dir / "tone16k.wav").string(), rec, 1, file_fs);
  const auto scene_path = dir / "file.scene";
  {
    std::ofstream out(scene_path);
    out << "scene{ duration: 2.5 snr_db: inf\n"
           "  source_1{ signal: file file: \"tone16k.wav\" position_1{ x: 1 y: 0 z: 0 } }\n}\n";
  }
  const scene sc = load_scene(scene_path.string());
  ASSERT_EQ(sc.sources.size(), 1u);
  EXPECT_EQ(std::filesystem::path(sc.sources[0].file), dir / "tone16k.wav");
  const auto r = render(sc, make_settings({{0.0, 0.0, 0.0}}));
  const auto x = channel(r, 0);
  // Unit RMS over the file's active parts, at 1 m: amplitude sqrt(2), at 1 kHz after resampling to 48 kHz.
  const auto n0 = static_cast<std::size_t>(0.1 * fs), n1 = static_cast<std::size_t>(0.4 * fs);
  const double amplitude = 2.0 * std::abs(dft_at(x, 1000.0, n0, n1)) / (0.5 * static_cast<double>(n1 - n0));
  EXPECT_NEAR(amplitude, std::numbers::sqrt2, 0.03);
  EXPECT_LT(rms(x, 0.6, 0.9), 1e-3);  // the silent middle of the file
  const auto& active = r.truth["sources"][0]["active"];
  ASSERT_EQ(active.size(), 2u);
  EXPECT_NEAR(active[0][1].get<double>(), 0.5, 0.03);
  EXPECT_NEAR(active[1][0].get<double>(), 1.0, 0.03);
  EXPECT_NEAR(active[1][1].get<double>(), 2.0, 0.03);  // the file ends before the scene

  // A missing file is reported when the scene is read, at its key.
  {
    std::ofstream out(scene_path);
    out << "scene{ source_1{ signal: file file: missing.wav position_1{ x: 1 y: 0 z: 0 } } }\n";
  }
  try {
    (void)load_scene(scene_path.string());
    FAIL() << "expected input_error";
  } catch (const input_error& e) {
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_EQ(e.problems()[0].key_path, "scene.source_1.file");
    EXPECT_EQ(e.problems()[0].line, 1);
  }
  std::filesystem::remove_all(dir);
}

TEST(sim, write_audio_round_trips_and_names_the_path_on_failure) {
  const auto dir = std::filesystem::temp_directory_path() / ("earshot_test_sim_audio_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::vector<float> x(2 * 480);
  for (std::size_t n = 0; n < x.size(); ++n) x[n] = static_cast<float>(0.5 * std::sin(0.01 * static_cast<double>(n)));
  const std::string wav = (dir / "a.wav").string(), flac = (dir / "a.flac").string();
  write_audio(wav, x, 2, fs);
  write_audio(flac, x, 2, fs);
  const auto wav_back = read_first_channel(wav, fs), flac_back = read_first_channel(flac, fs);
  ASSERT_EQ(wav_back.size(), 480u);
  ASSERT_EQ(flac_back.size(), 480u);
  for (std::size_t n = 0; n < 480; ++n) {
    EXPECT_EQ(wav_back[n], x[2 * n]);
    EXPECT_NEAR(flac_back[n], x[2 * n], 1e-6);
  }
  const std::string bad = (dir / "no_such_dir" / "b.wav").string();
  try {
    write_audio(bad, x, 2, fs);
    FAIL() << "expected runtime_failure";
  } catch (const runtime_failure& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
  EXPECT_THROW(write_audio((dir / "c.mp3").string(), x, 2, fs), runtime_failure);
  std::filesystem::remove_all(dir);
}

TEST(sim, demo_scene_is_the_papers_third_experiment) {
  const scene sc = demo_scene();
  EXPECT_DOUBLE_EQ(sc.duration_s, 32.5);
  EXPECT_DOUBLE_EQ(sc.snr_db, 25.0);
  // In a reverberant office (issue 6): RT60 0.5 s, a fan (role: noise) at a fixed point.
  EXPECT_TRUE(sc.room.enabled);
  EXPECT_DOUBLE_EQ(sc.room.rt60_s, 0.5);
  ASSERT_EQ(sc.sources.size(), 2u);
  EXPECT_EQ(sc.sources[1].signal, signal_kind::fan);
  EXPECT_TRUE(sc.sources[1].noise);
  EXPECT_EQ(sc.sources[1].motion, motion_kind::fixed);
  EXPECT_FALSE(sc.sources[0].noise);
  const auto& src = sc.sources[0];
  EXPECT_EQ(src.signal, signal_kind::speech);
  EXPECT_EQ(src.motion, motion_kind::hop);
  EXPECT_DOUBLE_EQ(src.hop_s, 2.5);
  ASSERT_EQ(src.positions.size(), 13u);
  std::vector<int> quadrants(4, 0);
  for (const auto& w : src.positions) {
    const double d = norm(w.position_m);
    EXPECT_GE(d, 0.5 - 1e-9);
    EXPECT_LE(d, 3.0 + 1e-9);
    EXPECT_GE(w.position_m.z, -0.4 - 1e-9);
    EXPECT_LE(w.position_m.z, 0.6 + 1e-9);
    const double az = azimuth_deg(w.position_m);
    ++quadrants[static_cast<std::size_t>(std::clamp(static_cast<int>(std::floor((az + 180.0) / 90.0)), 0, 3))];
  }
  for (int q : quadrants) EXPECT_GE(q, 2);
  // Every 2.5 s a new position: 12 changes over 32.5 s, each at a multiple of 2.5 s.
  const auto r = render(sc, make_settings({mic_a, mic_b}));
  const auto& changes = r.truth["sources"][0]["changes"];
  ASSERT_EQ(changes.size(), 12u);
  for (std::size_t j = 0; j < 12; ++j) EXPECT_NEAR(changes[j].get<double>(), 2.5 * static_cast<double>(j + 1), 1e-9);
  // Every position fits in the room (render() would throw otherwise); the fan is well below the talker.
  EXPECT_NEAR(r.truth["room"]["rt60"].get<double>(), 0.5, 1e-6);
  const double talker_db = r.truth["sources"][0]["mic_level_db"].get<double>();
  const double fan_db = r.truth["noise_sources"][0]["mic_level_db"].get<double>();
  EXPECT_GT(talker_db - fan_db, 10.0);
  EXPECT_LT(talker_db - fan_db, 25.0);
}

TEST(sim, example_scenes_load) {
  const std::filesystem::path dir = std::filesystem::path(EARSHOT_SOURCE_DIR) / "scenes";
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".scene") continue;
    ++count;
    EXPECT_NO_THROW({
      const scene sc = load_scene(entry.path().string());
      EXPECT_FALSE(sc.sources.empty()) << entry.path();
    }) << entry.path();
  }
  EXPECT_GE(count, 3);
}
