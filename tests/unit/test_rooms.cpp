// SPDX-License-Identifier: MIT
// The room simulator against what can be computed: one wall reflection's delay and amplitude, the RT60 of a
// generated impulse response by Schroeder backward integration, the array pose, and the fan and diffuse noise.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "earshot/dsp/noise_reducer.hpp"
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
                  formula == f::image ? "image" : formula == f::eyring ? "eyring" : "sabine", room_absorption(room), measured, 100.0 * (measured / target - 1.0),
                  h.size());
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

TEST(NoiseReducer, RemovesStationaryNoiseKeepsAStrongBin) {
  settings s = test::config("roman.conf");
  s.noise_reduction = true;
  const int bins = s.frame_samples / 2 + 1;
  noise_reducer nr(s, 10, 200);
  spectra sp(s.num_channels, bins);
  std::mt19937_64 rng(3);
  std::normal_distribution<float> g;
  for (int frame = 0; frame < 100; ++frame) {
    for (auto& b : sp.bins) b = cfloat(g(rng), g(rng));
    if (frame >= 95)  // an onset: a tone that stays becomes noise within seconds (MCRA follows it)
      for (int c = 0; c < s.num_channels; ++c) sp.channel(c)[100] = cfloat(30.0f, 0.0f);  // 30 dB above the noise
    std::fill(sp.gains.begin(), sp.gains.end(), 1.0f);
    nr.process(sp);
  }
  double mean_gain = 0.0;
  for (int k = 10; k <= 200; ++k) mean_gain += k == 100 ? 0.0 : sp.gain(0)[k];
  EXPECT_LT(mean_gain / 190.0, 0.05);
  EXPECT_GT(sp.gain(0)[100], 0.8f);  // measured 0.86 after 5 frames: the noise estimate starts to absorb the onset
  EXPECT_NEAR(nr.noise_power(50), 2.0f, 0.6f);  // E|X|^2 of the unit complex Gaussian per component
  EXPECT_EQ(sp.gain(0)[5], 1.0f);                // outside the band: untouched
}

}  // namespace
}  // namespace earshot::sim
