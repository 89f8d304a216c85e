// SPDX-License-Identifier: MIT
// The streaming IIR band-pass of the filtered JACK pass-through (dsp/iir_bandpass.hpp): its response at and
// around the corners, the measured gain of sines matches the designed one, and the output does not depend on how
// the input is cut into blocks (what lets the live pass-through equal an offline filtering bit for bit).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <random>
#include <vector>

#include "earshot/filter/iir_bandpass.hpp"

using earshot::iir_bandpass;

namespace {
double db(double m) { return 20.0 * std::log10(m); }
}  // namespace

TEST(rt, iir_bandpass_response) {
  const iir_bandpass f(100.0, 8000.0, 48000.0, 1);
  EXPECT_EQ(f.num_sections(), 4u);
  EXPECT_NEAR(db(f.magnitude_at(1000.0)), 0.0, 0.05);
  EXPECT_NEAR(db(f.magnitude_at(100.0)), -3.01, 0.05);
  EXPECT_NEAR(db(f.magnitude_at(8000.0)), -3.01, 0.05);
  EXPECT_LT(db(f.magnitude_at(50.0)), -23.0);     // an octave below: 4th order, about -24 dB
  EXPECT_LT(db(f.magnitude_at(16000.0)), -20.0);  // an octave above (the bilinear transform steepens it)
  EXPECT_LT(f.magnitude_at(0.0), 1e-6);
  const iir_bandpass low_only(0.0, 2000.0, 48000.0, 1);
  EXPECT_EQ(low_only.num_sections(), 2u);
  EXPECT_NEAR(low_only.magnitude_at(0.0), 1.0, 1e-9);
  const iir_bandpass high_only(300.0, 24000.0, 48000.0, 1);
  EXPECT_EQ(high_only.num_sections(), 2u);
  EXPECT_THROW(iir_bandpass(2000.0, 1000.0, 48000.0, 1), std::invalid_argument);
  EXPECT_THROW(iir_bandpass(100.0, 1000.0, 48000.0, 0), std::invalid_argument);
}

TEST(rt, iir_bandpass_filters_sines_as_designed) {
  for (double freq : {60.0, 100.0, 440.0, 4000.0, 8000.0, 12000.0}) {
    iir_bandpass f(100.0, 8000.0, 48000.0, 1);
    const std::size_t n = 48000;
    std::vector<float> x(n), y(n);
    for (std::size_t i = 0; i < n; ++i)
      x[i] = static_cast<float>(std::sin(2.0 * std::numbers::pi * freq * static_cast<double>(i) / 48000.0));
    f.process(0, x.data(), y.data(), n);
    double px = 0, py = 0;
    for (std::size_t i = n / 2; i < n; ++i) {  // steady state
      px += static_cast<double>(x[i]) * x[i];
      py += static_cast<double>(y[i]) * y[i];
    }
    EXPECT_NEAR(std::sqrt(py / px), f.magnitude_at(freq), 0.01) << freq << " Hz";
  }
}

TEST(rt, iir_bandpass_output_does_not_depend_on_block_sizes) {
  constexpr int channels = 3;
  const std::size_t n = 20000;
  std::mt19937 rng(11);
  std::normal_distribution<float> noise;
  std::vector<std::vector<float>> x(channels, std::vector<float>(n));
  for (auto& v : x)
    for (float& s : v) s = noise(rng);
  iir_bandpass whole(200.0, 5000.0, 48000.0, channels), pieces(200.0, 5000.0, 48000.0, channels);
  std::uniform_int_distribution<std::size_t> size(1, 700);
  for (int c = 0; c < channels; ++c) {
    std::vector<float> a(n), b(x[static_cast<std::size_t>(c)]);
    whole.process(c, x[static_cast<std::size_t>(c)].data(), a.data(), n);
    for (std::size_t i = 0; i < n;) {  // in place, in random pieces
      const std::size_t k = std::min(size(rng), n - i);
      pieces.process(c, b.data() + i, b.data() + i, k);
      i += k;
    }
    EXPECT_EQ(std::memcmp(a.data(), b.data(), n * sizeof(float)), 0) << "channel " << c;
  }
  // Silence after the noise decays to exact zeros (no subnormal tail).
  std::vector<float> zeros(48000, 0.0f), out(48000);
  whole.process(0, zeros.data(), out.data(), zeros.size());
  EXPECT_EQ(out.back(), 0.0f);
}
