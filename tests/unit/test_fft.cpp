// SPDX-License-Identifier: MIT
// The FFT wrappers with the chain's saved plans (src/dsp/fft.cpp, chain_wisdom; docs/BENCHMARKS.md "FFTW plans
// from saved wisdom"): the default chain's transforms are planned from the wisdom, and they still transform.
#include <gtest/gtest.h>

#include <fftw3.h>

#include <cmath>
#include <cstddef>
#include <random>
#include <utility>
#include <vector>

#include "earshot/dsp/fft.hpp"

namespace {

using earshot::cfloat;
using earshot::fft_buffer;
using earshot::inverse_real_fft;
using earshot::real_fft;

// Whether FFTW holds wisdom for a batch of `count` c2r (or r2c) transforms of n, laid out as the wrappers lay them.
bool has_wisdom(int n, int count, bool inverse) {
  fft_buffer<float> r(static_cast<std::size_t>(n) * count);
  fft_buffer<cfloat> c(static_cast<std::size_t>(n / 2 + 1) * count);
  auto* cc = reinterpret_cast<fftwf_complex*>(c.data());
  const unsigned flags = FFTW_ESTIMATE | FFTW_WISDOM_ONLY;
  fftwf_plan p = inverse ? fftwf_plan_many_dft_c2r(1, &n, count, cc, nullptr, 1, n / 2 + 1, r.data(), nullptr, 1, n,
                                                   flags)
                         : fftwf_plan_many_dft_r2c(1, &n, count, r.data(), nullptr, 1, n, cc, nullptr, 1, n / 2 + 1,
                                                   flags);
  if (!p) return false;
  fftwf_destroy_plan(p);
  return true;
}

TEST(Fft, ChainTransformsArePlannedFromTheSavedWisdom) {
  // The wisdom's codelets use AVX; on a CPU without it FFTW forgets the entries and plans as before.
  if (!__builtin_cpu_supports("avx")) GTEST_SKIP() << "CPU without AVX: the saved plans do not apply";
  const real_fft forward(4096, 6);  // the first plan imports the wisdom
  EXPECT_TRUE(has_wisdom(4096, 6, false));
  EXPECT_TRUE(has_wisdom(4096, 15, true));
  EXPECT_TRUE(has_wisdom(16384, 1, true));
  // A size the wisdom does not hold: planned by FFTW_ESTIMATE, as before.
  EXPECT_FALSE(has_wisdom(2048, 6, false));
}

TEST(Fft, ChainTransformsRoundTrip) {
  // inverse(forward(x)) = n x for the chain's batch sizes (the saved plans compute the same transforms).
  for (const auto& [n, count] : {std::pair<std::size_t, std::size_t>{4096, 6}, {4096, 15}, {16384, 1}}) {
    real_fft f(n, count);
    inverse_real_fft inv(n, count);
    std::mt19937 rng(3);
    std::normal_distribution<float> g;
    std::vector<float> x(n * count);
    for (auto& v : x) v = g(rng);
    for (std::size_t i = 0; i < x.size(); ++i) f.input()[i] = x[i];
    f.execute();
    for (std::size_t i = 0; i < f.num_bins() * count; ++i) inv.input()[i] = f.output()[i];
    inv.execute();
    double worst = 0;
    for (std::size_t i = 0; i < x.size(); ++i)
      worst = std::max(worst, std::abs(static_cast<double>(inv.output()[i]) / static_cast<double>(n) - x[i]));
    EXPECT_LT(worst, 1e-4) << n << " x " << count;
  }
}

}  // namespace
