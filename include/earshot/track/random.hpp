// SPDX-License-Identifier: MIT
// The tracker's random numbers: xoshiro256** (Blackman & Vigna) seeded through splitmix64, uniform variates from
// its top 53 (or 24) bits and Gaussian variates by the polar method, all our own code, so that a seed gives the
// same run with every standard library. Real-time safe: no allocation, no system calls.
#pragma once

#include <cmath>
#include <cstdint>

namespace earshot {

class track_rng {
 public:
  explicit track_rng(std::uint64_t seed = 1) noexcept { reseed(seed); }

  void reseed(std::uint64_t seed) noexcept {
    std::uint64_t x = seed;
    for (auto& w : s_) w = splitmix(x);
    has_spare_ = false;
  }

  std::uint64_t next() noexcept {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  /// Uniform in [0, 1).
  double uniform() noexcept { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform in [-1, 1), single precision.
  float symmetric_float() noexcept { return static_cast<float>(next() >> 40) * 0x1.0p-23f - 1.0f; }

  /// Standard normal (polar method; the second value of each pair is kept for the next call).
  float normal() noexcept {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    float u, v, q;
    do {
      u = symmetric_float();
      v = symmetric_float();
      q = u * u + v * v;
    } while (q >= 1.0f || q == 0.0f);
    const float f = std::sqrt(-2.0f * std::log(q) / q);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  static std::uint64_t splitmix(std::uint64_t& x) noexcept {
    std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  std::uint64_t s_[4];
  float spare_ = 0.0f;
  bool has_spare_ = false;
};

}  // namespace earshot
