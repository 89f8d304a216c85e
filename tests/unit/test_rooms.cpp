// SPDX-License-Identifier: MIT
// The room simulator against what can be computed: one wall reflection's delay and amplitude, the RT60 of a
// generated impulse response by Schroeder backward integration, the array pose, and the fan and diffuse noise.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "earshot/beam/grid.hpp"
#include "earshot/beam/srp.hpp"
#include "earshot/beam/tdoa.hpp"
#include "earshot/filter/noise_reducer.hpp"
#include "earshot/beam/peak.hpp"
#include "earshot/detect/activity.hpp"
#include "earshot/reduce/sector_maps.hpp"
#include "earshot/reduce/two_step_average.hpp"
#include "earshot/sim/scene.hpp"
#include "support.hpp"

namespace earshot::sim {
namespace {

constexpr double fs = 48000.0;
constexpr double c = 343.0;

TEST(Room, SingleWallReflectionDelayAndAmplitude) {
  room_spec room;
  room.enabled = true;
  room.size_m = {20.0, 20.0, 20.0};
  room.absorption = 0.36;  // beta = 0.8
  room.max_order = 1;
  room.highpass_hz = 0.0;  // the pure images
  const vec3 s{1.0, 10.0, 10.0}, m{3.0, 10.25, 10.0};
  const auto h = room_impulse_response(room, s, m, fs, c, true);
  // Direct path: |s - m|; image behind the wall x = 0: (-1, 10, 10). Every other wall's image is > 15 m away.
  const double direct = norm(s - m), image = norm(vec3{-1.0, 10.0, 10.0} - m);
  for (const auto& [dist, amp] : {std::pair{direct, 1.0 / direct}, std::pair{image, 0.8 / image}}) {
    const double delay = fs * dist / c;
    double sum = 0.0, moment = 0.0;
    for (long n = static_cast<long>(delay) - 30; n <= static_cast<long>(delay) + 30; ++n) {
      sum += h[static_cast<std::size_t>(n)];
      moment += static_cast<double>(n) * h[static_cast<std::size_t>(n)];
    }
    EXPECT_NEAR(sum, amp, 1e-3 * amp) << dist;
    EXPECT_NEAR(moment / sum, delay, 0.05) << dist;
  }
  // Nothing else until the next image (the wall y = 20 at about 19.5 m).
  double between = 0.0;
  for (long n = static_cast<long>(fs * image / c) + 40; n < static_cast<long>(fs * 15.0 / c); ++n)
    between += std::abs(h[static_cast<std::size_t>(n)]);
  EXPECT_LT(between, 1e-4);
}

/// RT60 from T30 (-5 to -35 dB of the Schroeder curve, least-squares line).
double schroeder_rt60(const std::vector<float>& h) {
  std::vector<double> edc(h.size() + 1, 0.0);
  for (std::size_t n = h.size(); n-- > 0;) edc[n] = edc[n + 1] + static_cast<double>(h[n]) * h[n];
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  std::size_t count = 0;
  for (std::size_t n = 0; n < h.size(); ++n) {
    const double db = 10.0 * std::log10(edc[n] / edc[0]);
    if (db > -5.0 || db < -35.0) continue;
    const double t = static_cast<double>(n) / fs;
    sx += t;
    sy += db;
    sxx += t * t;
    sxy += t * db;
    ++count;
  }
  const double slope = (count * sxy - sx * sy) / (count * sxx - sx * sx);
  return -60.0 / slope;
}

TEST(Room, Rt60BySchroederIntegrationWithin15Percent) {
  using f = room_spec::formula;
  for (const f formula : {f::image, f::eyring, f::sabine})
    for (const double target : {0.2, 0.5, 0.8}) {
      room_spec room;
      room.enabled = true;
      room.size_m = {6.0, 5.0, 3.0};
      room.rt60_s = target;
      room.rt60_formula = formula;
      const auto h = room_impulse_response(room, {1.5, 3.6, 1.7}, {3.9, 2.1, 1.2}, fs, c, true);
      const double measured = schroeder_rt60(h);
      std::printf("rt60 target %.2f s (%s): absorption %.3f, measured %.3f s (%+.1f %%), %zu taps\n", target,
                  formula == f::image    ? "image"
                  : formula == f::eyring ? "eyring"
                                         : "sabine",
                  room_absorption(room), measured, 100.0 * (measured / target - 1.0), h.size());
      if (formula == f::image) {
        EXPECT_NEAR(measured, target, 0.15 * target);
      }
    }
}

TEST(Room, ArrayPoseMapsArrayFrameToRoom) {
  room_spec room;
  room.array_position_m = {2.0, 1.0, 1.5};
  room.array_yaw_deg = 90.0;
  const vec3 p = room_point(room, {1.0, 0.0, 0.25});  // 1 m ahead of the array: +y in the room after 90 degrees
  EXPECT_NEAR(p.x, 2.0, 1e-12);
  EXPECT_NEAR(p.y, 2.0, 1e-12);
  EXPECT_NEAR(p.z, 1.75, 1e-12);
}

TEST(Room, FanNoiseIsUnitRmsAndStationary) {
  const auto x = fan_noise(static_cast<std::size_t>(fs * 4), fs, 5);
  double total = 0, first = 0, second = 0;
  for (std::size_t n = 0; n < x.size(); ++n) {
    const double v = static_cast<double>(x[n]) * x[n];
    total += v;
    (n < x.size() / 2 ? first : second) += v;
  }
  EXPECT_NEAR(total / static_cast<double>(x.size()), 1.0, 1e-3);
  EXPECT_NEAR(10 * std::log10(first / second), 0.0, 0.5);
}

TEST(Room, ReverberantSceneRendersTruthInArrayFrame) {
  const settings s = test::config("roman.conf");
  scene sc;
  sc.duration_s = 1.0;
  sc.snr_db = 30.0;
  sc.room.enabled = true;
  sc.room.rt60_s = 0.3;
  sc.room.array_yaw_deg = 45.0;
  source_spec talker;
  talker.id = 1;
  talker.signal = signal_kind::white;
  talker.positions.push_back({0.0, {1.0, 0.5, 0.0}});
  source_spec fan = talker;
  fan.id = 2;
  fan.signal = signal_kind::fan;
  fan.noise = true;
  fan.positions[0].position_m = {-1.0, 0.5, 0.3};
  sc.sources = {talker, fan};
  sc.diffuse.snr_db = 20.0;
  const rendering r = render(sc, s);
  ASSERT_EQ(r.truth["sources"].size(), 1u);
  ASSERT_EQ(r.truth["noise_sources"].size(), 1u);
  EXPECT_EQ(r.truth["sources"][0]["positions"][0]["x"], 1.0);
  EXPECT_GT(r.truth["diffuse_rms"].get<double>(), 0.0);
  EXPECT_FALSE(r.truth["room"].is_null());
  for (float v : r.interleaved) ASSERT_TRUE(std::isfinite(v));
  // A source outside the room is reported.
  sc.sources[0].positions[0].position_m = {30.0, 0.0, 0.0};
  EXPECT_THROW(render(sc, s), input_error);
}

TEST(NoiseReducer, StationaryNoiseGetsALowWeightAStrongOnsetAHighOne) {
  settings s = test::config("roman.conf");
  s.noise_reduction = true;
  const int bins = s.frame_samples / 2 + 1;
  noise_reducer nr(s, 10, 200);
  spectra sp(s.num_channels, bins);
  std::mt19937_64 rng(3);
  std::normal_distribution<float> g;
  double noise_weight = 0.0, noise_presence = 0.0;
  float onset_weight = 0.0f;
  int counted = 0;
  for (int frame = 0; frame < 100; ++frame) {
    for (auto& b : sp.bins) b = cfloat(g(rng), g(rng));
    if (frame >= 95)  // an onset: a tone 30 dB above the noise
      for (int c = 0; c < s.num_channels; ++c) sp.channel(c)[100] = cfloat(30.0f, 0.0f);
    std::fill(sp.weight.begin(), sp.weight.end(), 1.0f);
    std::fill(sp.presence.begin(), sp.presence.end(), 1.0f);
    nr.process(sp);
    if (frame == 95) onset_weight = sp.weight[100];
    if (frame >= 60)
      for (int k = 10; k <= 200; ++k)
        if (k != 100) {
          noise_weight += sp.weight[static_cast<std::size_t>(k)];
          noise_presence += sp.presence[static_cast<std::size_t>(k)];
          ++counted;
        }
  }
  EXPECT_LT(noise_weight / counted, 0.1);    // stationary noise: a soft weight near xi_min
  EXPECT_GT(noise_weight / counted, 0.0);    // ... but never a gate: every bin keeps a vote
  EXPECT_LT(noise_presence / counted, 0.3);  // and it is learnt as noise
  EXPECT_GT(onset_weight, 0.95f);
  // Four frames later the tone is still there, but held steady it counts as the tail of the frames before
  // (precedence: only what a bin gains over its recent past is direct sound), so it weighs far less than at its
  // onset; it is still not noise.
  EXPECT_LT(sp.weight[100], 0.5f * onset_weight);
  EXPECT_GT(sp.presence[100], 0.9f);
  EXPECT_NEAR(nr.noise_power(50), 2.0f, 0.6f);  // E|X|^2 of the unit complex Gaussian per component
  EXPECT_EQ(sp.weight[5], 1.0f);                // outside the band: untouched
  EXPECT_EQ(sp.gains[5], 1.0f);                 // the band gains are the band filter's, not touched here
}

TEST(NoiseReducer, ReverberationEstimateDecaysByTheRt60PerHop) {
  settings s = test::config("roman.conf");
  s.reverb_rt60_s = 0.5;
  noise_reducer nr(s, 10, 20);
  // 60 dB per 0.5 s: 6 dB per 50 ms hop.
  EXPECT_NEAR(10.0 * std::log10(nr.reverb_decay()), -6.0, 1e-4);
  spectra sp(s.num_channels, s.frame_samples / 2 + 1);
  auto fill = [&](float amplitude) {
    for (auto& b : sp.bins) b = cfloat(amplitude, 0.0f);
    nr.process(sp);
  };
  for (int i = 0; i < 40; ++i) fill(1.0f);         // noise: power 1
  const float excess = 1e4f - nr.noise_power(15);  // what the loud frame will hold above the noise before it
  fill(100.0f);                                    // a loud frame (40 dB above)
  fill(1.0f);  // then silence: the frame before is now taken as tail, (1 - gamma) of its excess
  const float first = nr.reverb_power(15);
  EXPECT_NEAR(first / excess, 1.0f - nr.reverb_decay(), 0.002f);
  for (int hop = 0; hop < 3; ++hop) {  // nothing new above the noise: the tail decays 6 dB per hop
    const float before = nr.reverb_power(15);
    fill(1.0f);
    EXPECT_NEAR(nr.reverb_power(15) / before, nr.reverb_decay(), 0.01f) << hop;
  }
  s.reverb_rt60_s = 0.0;
  noise_reducer dry(s, 10, 20);
  EXPECT_EQ(dry.reverb_decay(), 0.0f);
  for (int i = 0; i < 40; ++i) {
    for (auto& b : sp.bins) b = cfloat(i == 30 ? 100.0f : 1.0f, 0.0f);
    dry.process(sp);
    EXPECT_EQ(dry.reverb_power(15), 0.0f) << i;  // RT60 0: no reverberation term
  }
}

namespace {
// X_c(k) = F(k) exp(-j 2 pi k d_c / n) of a point source at p (d_c: its delay to mic c in samples).
void point_source(const settings& s, vec3 p, const std::vector<cfloat>& f, spectra& sp, bool add) {
  const auto mics = s.mics_array_frame();
  const double per_m = s.sample_rate_hz / s.speed_of_sound_m_s;
  for (int c = 0; c < s.num_channels; ++c) {
    const double d = norm(p - mics[static_cast<std::size_t>(c)]) * per_m;
    for (int k = 0; k < sp.num_bins; ++k) {
      const double a = -2.0 * std::numbers::pi * k * d / s.frame_samples;
      const cfloat v =
          f[static_cast<std::size_t>(k)] * cfloat(static_cast<float>(std::cos(a)), static_cast<float>(std::sin(a)));
      sp.channel(c)[k] = add ? sp.channel(c)[k] + v : v;
    }
  }
}
}  // namespace

TEST(NoiseSubtraction, DirectionalNoiseCrossSpectrumConvergesAndIsRemoved) {
  settings s = test::config("roman.conf");
  s.noise_reduction = true;
  s.noise_subtraction = true;
  s.recursion_depth = 2;
  const sphere_grid grid(s.radii_m, s.recursion_depth);
  const tdoa_table tdoa(grid, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  srp_frequency srp(s, tdoa);
  settings plain_s = s;
  plain_s.noise_subtraction = false;
  srp_frequency plain(plain_s, tdoa);
  energy_map map(grid.num_points()), plain_map(grid.num_points());
  const int bins = s.frame_samples / 2 + 1;
  spectra sp(s.num_channels, bins);
  std::fill(sp.presence.begin(), sp.presence.end(), 0.0f);  // noise only
  const vec3 fan{-0.4, -1.9, -0.7};
  std::mt19937_64 rng(5);
  std::normal_distribution<float> g;
  std::vector<cfloat> f(static_cast<std::size_t>(bins));
  const bin_range band = band_bins(s.band_low_hz, s.band_high_hz, s.frame_samples, s.sample_rate_hz);
  int noise_active = 0, plain_active = 0;
  for (int frame = 0; frame < 200; ++frame) {
    for (auto& v : f) v = cfloat(g(rng), g(rng));  // E|F|^2 = 2
    point_source(s, fan, f, sp, false);
    srp.process(sp, map);
    plain.process(sp, plain_map);
    if (frame >= 100) {
      noise_active += find_peak(map).energy > 6.0f * map.noise_sigma ? 1 : 0;
      plain_active += find_peak(plain_map).energy > 6.0f * plain_map.noise_sigma ? 1 : 0;
    }
  }
  // The estimate converges to E[X_i X_j*] = 2 exp(-j w (d_i - d_j)): ~80 frames averaged, ~11 % per bin.
  const auto mics = s.mics_array_frame();
  const double per_m = s.sample_rate_hz / s.speed_of_sound_m_s;
  double err = 0.0;
  int count = 0;
  for (std::size_t q = 0; q < tdoa.num_pairs(); ++q) {
    const auto [i, j] = tdoa.pairs()[q];
    const double tau =
        (norm(fan - mics[static_cast<std::size_t>(i)]) - norm(fan - mics[static_cast<std::size_t>(j)])) * per_m;
    for (int k = band.first; k <= band.last; k += 7) {
      const double a = -2.0 * std::numbers::pi * k * tau / s.frame_samples;
      const std::complex<double> expected = 2.0 * std::complex<double>(std::cos(a), std::sin(a));
      const auto n = srp.noise_cross_spectrum(q, k);
      err += std::abs(std::complex<double>(n.real(), n.imag()) - expected) / 2.0;
      ++count;
    }
  }
  std::printf("noise cross-spectrum: mean relative error %.3f\n", err / count);
  EXPECT_LT(err / count, 0.2);
  // Removed: the fan is no longer the map's maximum, nor above the detector's 6 sigma.
  EXPECT_LT(srp.energy_at(fan), 0.02f * plain.energy_at(fan));
  EXPECT_GT(plain.energy_at(fan), 0.5f);
  EXPECT_EQ(plain_active, 100);
  EXPECT_LE(noise_active, 5);
  // Without subtraction (and with noise reduction off) the estimate stays 0.
  EXPECT_EQ(plain.noise_cross_spectrum(0, 100), cfloat(0.0f, 0.0f));
}

TEST(NoiseSubtraction, ATalkerOverTheLearntNoiseWins) {
  settings s = test::config("roman.conf");
  s.noise_reduction = true;
  s.recursion_depth = 2;
  const sphere_grid grid(s.radii_m, s.recursion_depth);
  const tdoa_table tdoa(grid, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  srp_frequency srp(s, tdoa);
  energy_map map(grid.num_points());
  const int bins = s.frame_samples / 2 + 1;
  spectra sp(s.num_channels, bins);
  const vec3 fan{-0.4, -1.9, -0.7}, talker{1.5, 1.3, 0.35};
  std::mt19937_64 rng(6);
  std::normal_distribution<float> g;
  std::vector<cfloat> f(static_cast<std::size_t>(bins)), t(static_cast<std::size_t>(bins));
  for (int frame = 0; frame < 120; ++frame) {
    for (auto& v : f) v = cfloat(g(rng), g(rng));
    point_source(s, fan, f, sp, false);
    const bool talking = frame >= 100;
    std::fill(sp.presence.begin(), sp.presence.end(), 0.0f);
    if (talking) {
      // A talker as loud as the fan in a tenth of the bins (where the presence detector sees it), absent elsewhere.
      for (int k = 0; k < bins; ++k)
        t[static_cast<std::size_t>(k)] = k % 10 == 0 ? cfloat(g(rng), g(rng)) * 3.0f : cfloat(0.0f, 0.0f);
      point_source(s, talker, t, sp, true);
      for (int k = 0; k < bins; k += 10) sp.presence[static_cast<std::size_t>(k)] = 1.0f;
    }
    srp.process(sp, map);
    if (talking) {
      const auto pk = find_peak(map);
      EXPECT_LT(angle_between_deg(grid.points()[pk.index], talker), 10.0) << frame;
    }
  }
}

}  // namespace
}  // namespace earshot::sim

namespace earshot::sim {
// With noise reduction the SNR weight can leave a frame a narrow band; its correlation's sidelobes are wider than
// tracker.suppress_samples. suppress() then removes the source's modelled correlation, not only the lags around
// its TDOAs: what is left of a single source is far below what the zeroing alone leaves (the same spectrum, its
// narrow band made by the band gains with noise reduction off).
TEST(NoiseReduction, SuppressionRemovesANarrowBandSourcesSidelobes) {
  settings s = test::config("roman.conf");
  s.noise_reduction = true;
  s.noise_subtraction = false;
  s.recursion_depth = 2;
  settings plain_s = s;
  plain_s.noise_reduction = false;
  const sphere_grid grid(s.radii_m, s.recursion_depth);
  const tdoa_table tdoa(grid, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  srp_frequency srp(s, tdoa), plain(plain_s, tdoa);
  energy_map map(grid.num_points()), plain_map(grid.num_points());
  const int bins = s.frame_samples / 2 + 1;
  spectra weighted(s.num_channels, bins), gained(s.num_channels, bins);
  std::vector<cfloat> f(static_cast<std::size_t>(bins), cfloat(1.0f, 0.0f));
  const vec3 source{1.2, 0.8, 0.3};
  point_source(s, source, f, weighted, false);
  point_source(s, source, f, gained, false);
  const double hz = s.sample_rate_hz / s.frame_samples;
  for (int k = 0; k < bins; ++k) {
    const float w = k * hz >= 600.0 && k * hz <= 1000.0 ? 1.0f : 0.003f;  // the weight's floor, -25 dB
    weighted.weight[static_cast<std::size_t>(k)] = w;
    for (int c = 0; c < s.num_channels; ++c) gained.gain(c)[k] = std::sqrt(w);
  }
  srp.process(weighted, map);
  plain.process(gained, plain_map);
  // The same correlations before suppression (the normalisations differ: S leaves the SNR weight out).
  const peak_result first = find_peak(map), plain_first = find_peak(plain_map);
  EXPECT_EQ(first.index, plain_first.index);
  const float peak = first.energy, plain_peak = plain_first.energy;
  ASSERT_GT(peak, 0.0f);
  ASSERT_GT(plain_peak, 0.0f);
  const auto width = static_cast<float>(s.tracker.suppress_samples);
  ASSERT_TRUE(srp.suppress(source, width));
  ASSERT_TRUE(plain.suppress(source, width));
  srp.recompute(map);
  plain.recompute(plain_map);
  const float left = find_peak(map).energy / peak, plain_left = find_peak(plain_map).energy / plain_peak;
  std::printf("narrow band: largest maximum left after suppression %.3f (zeroing only: %.3f) of the source's\n", left,
              plain_left);
  EXPECT_GT(plain_left, 0.2f);  // zeroing alone leaves sidelobes as strong maxima
  EXPECT_LT(left, 0.1f);
  EXPECT_LT(left, 0.25f * plain_left);
}
}  // namespace earshot::sim
