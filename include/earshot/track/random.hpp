// SPDX-License-Identifier: MIT
// The tracker's random numbers: xoshiro256** (Blackman & Vigna) seeded through splitmix64, uniform variates from
// its top 53 (or 24) bits and Gaussian variates by the ziggurat method (Marsaglia & Tsang 2000, 128 layers), all
// our own code, so that a seed gives the same run with every standard library. The ziggurat's tables are computed
// by the constructor and held in the object. Real-time safe: no allocation, no locks, no system calls.
#pragma once

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>

namespace earshot {

class track_rng {
 public:
  /// Number of layers of the ziggurat (a power of two; the layer index is the draw's low bits).
  static constexpr int layers = 128;
  /// Where the base layer's tail begins (Marsaglia & Tsang's r for 128 layers); |x| > tail_start only comes from
  /// the tail path.
  static constexpr double tail_start = 3.442619855899;
  /// Area of each layer under exp(-x^2/2) (the base layer's area includes the tail).
  static constexpr double layer_area = 9.91256303526217e-3;

  explicit track_rng(std::uint64_t seed = 1) noexcept {
    build_tables();
    reseed(seed);
  }

  void reseed(std::uint64_t seed) noexcept {
    std::uint64_t x = seed;
    for (auto& w : s_) w = splitmix(x);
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

  /// Standard normal by the ziggurat. One 64-bit draw gives the layer (low 7 bits), the sign (bit 32) and a 31-bit
  /// magnitude (bits 33-63), independent bits; about 97.2 % of draws return from the first comparison (the sum over
  /// layers of inner edge / outer edge, / 128), and 98.8 % of draws are accepted (sqrt(pi / 2) / (128 layer_area)).
  float normal() noexcept {
    for (;;) {
      const std::uint64_t u = next();
      const auto i = static_cast<std::size_t>(u & (layers - 1));
      const auto m = static_cast<std::uint32_t>(u >> 33);
      const float x = static_cast<float>(static_cast<std::int32_t>(m)) * width_[i];
      const auto sign = static_cast<std::uint32_t>(u >> 32) << 31;
      if (m < inner_[i]) return std::bit_cast<float>(std::bit_cast<std::uint32_t>(x) ^ sign);
      if (i == 0) return std::bit_cast<float>(std::bit_cast<std::uint32_t>(tail()) ^ sign);
      // Wedge of layer i (between its inner and outer edge): accept under the density.
      const float y = height_[i] + unit_open() * (height_[i + 1] - height_[i]);
      if (y < std::exp(-0.5f * x * x)) return std::bit_cast<float>(std::bit_cast<std::uint32_t>(x) ^ sign);
    }
  }

  /// Outer edge of layer i (0: the base layer's rectangle of area layer_area, wider than tail_start), for tests.
  double edge(int i) const noexcept { return static_cast<double>(width_[static_cast<std::size_t>(i)]) * 0x1.0p31; }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  static std::uint64_t splitmix(std::uint64_t& x) noexcept {
    std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  /// Uniform in (0, 1], single precision (never 0, so its logarithm is finite).
  float unit_open() noexcept { return static_cast<float>((next() >> 40) + 1) * 0x1.0p-24f; }

  /// |x| beyond tail_start with density proportional to exp(-x^2/2) (Marsaglia's exponential rejection).
  float tail() noexcept {
    const auto r = static_cast<float>(tail_start);
    for (;;) {
      const float x = -std::log(unit_open()) / r;
      const float y = -std::log(unit_open());
      if (y + y >= x * x) return r + x;
    }
  }

  /// Layers 1..127 are rectangles stacked from the base up, layer i spanning [0, edge_i) in x and
  /// [f(edge_i), f(edge_{i+1})) in height (edge_1 = tail_start, edge_128 = 0, f(x) = exp(-x^2/2)), each of area
  /// layer_area: edge_{i+1} = sqrt(-2 ln(layer_area / edge_i + f(edge_i))). Layer 0 is the base strip under
  /// f(tail_start) plus the tail, drawn as a rectangle of width layer_area / f(tail_start).
  void build_tables() noexcept {
    const auto f = [](double x) { return std::exp(-0.5 * x * x); };
    std::array<double, layers + 1> e{};
    e[0] = layer_area / f(tail_start);
    e[1] = tail_start;
    for (std::size_t i = 1; i + 1 < layers; ++i) e[i + 1] = std::sqrt(-2.0 * std::log(layer_area / e[i] + f(e[i])));
    e[layers] = 0.0;
    for (std::size_t i = 0; i < layers; ++i) {
      const double inner = i == 0 ? tail_start : e[i + 1];
      width_[i] = static_cast<float>(e[i] * 0x1.0p-31);
      inner_[i] = static_cast<std::uint32_t>(inner / e[i] * 0x1.0p31);
      height_[i] = static_cast<float>(i == 0 ? 0.0 : f(e[i]));
    }
    height_[layers] = 1.0f;
  }

  std::uint64_t s_[4];
  std::array<std::uint32_t, layers> inner_{};  ///< the magnitude below which layer i's draw is inside the density
  std::array<float, layers> width_{};          ///< layer i's outer edge / 2^31
  std::array<float, layers + 1> height_{};     ///< f at layer i's outer edge (height_[layers] = 1)
};

}  // namespace earshot
