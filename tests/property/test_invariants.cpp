// SPDX-License-Identifier: MIT
// Seeded invariants of the whole pipeline: rotating array and source together rotates the result; permuting
// microphones together with their channels changes nothing; one gain on all channels leaves the PHAT map as is.
#include <gtest/gtest.h>

#include <algorithm>

#include "earshot/pipeline/pipeline.hpp"
#include "support.hpp"

using namespace earshot;

namespace {

vec3 rotate(vec3 p, double yaw_deg, double pitch_deg) {
  const double a = deg_to_rad(yaw_deg), b = deg_to_rad(pitch_deg);
  const vec3 q{p.x * std::cos(b) + p.z * std::sin(b), p.y, -p.x * std::sin(b) + p.z * std::cos(b)};
  return {q.x * std::cos(a) - q.y * std::sin(a), q.x * std::sin(a) + q.y * std::cos(a), q.z};
}

frame_result run_one(const settings& s, const audio_frame& f) {
  pipeline p(s);
  frame_result r;
  p.process(f, r);
  return r;
}

}  // namespace

TEST(property, rotating_array_and_source_rotates_the_result) {
  const settings base = test::config("roman.conf");
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const double yaw = 23.0 * seed, pitch = 7.0 * seed - 20.0;
    const vec3 src = from_spherical_deg(50.0 * seed - 160.0, 8.0 * seed - 20.0, 1.0 + 0.4 * seed);
    settings rot = base;
    for (auto& m : rot.mic_positions_m) m = rotate(m, yaw, pitch);
    const auto a = run_one(base, test::point_source_frame(base, src, seed, 30));
    const auto b = run_one(rot, test::point_source_frame(rot, rotate(src, yaw, pitch), seed, 30));
    // The refined maximum is found between grid points, so it follows the rotation closely.
    EXPECT_LT(angle_between_deg(rotate(a.refined.position, yaw, pitch), b.refined.position), 1.5) << "seed " << seed;
    EXPECT_LT(angle_between_deg(b.refined.position, rotate(src, yaw, pitch)), 1.5) << "seed " << seed;
    EXPECT_NEAR(a.peak_energy, b.peak_energy, 0.05);
  }
}

TEST(property, permuting_microphones_with_their_channels_changes_nothing) {
  const settings s = test::config("roman.conf");
  std::vector<int> perm = {3, 0, 5, 1, 4, 2};
  settings sp = s;
  for (std::size_t i = 0; i < perm.size(); ++i) sp.mic_positions_m[i] = s.mic_positions_m[static_cast<std::size_t>(perm[i])];
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const vec3 src = from_spherical_deg(-100.0 + 45.0 * seed, 20.0 - 9.0 * seed, 0.5 * seed);
    const audio_frame f = test::point_source_frame(s, src, seed, 20);
    audio_frame g = f;
    for (std::size_t i = 0; i < perm.size(); ++i)
      std::copy(f.channel(perm[i]), f.channel(perm[i]) + f.num_samples, g.channel(static_cast<int>(i)));
    pipeline pa(s), pb(sp);
    frame_result ra, rb;
    pa.process(f, ra);
    pb.process(g, rb);
    EXPECT_EQ(ra.peak_index, rb.peak_index);
    float diff = 0;
    for (std::size_t i = 0; i < pa.energies().values.size(); ++i)
      diff = std::max(diff, std::abs(pa.energies().values[i] - pb.energies().values[i]));
    EXPECT_LT(diff, 1e-4f) << "seed " << seed;
  }
}

TEST(property, one_gain_on_all_channels_leaves_the_phat_map_unchanged) {
  const settings s = test::config("roman.conf");
  for (double gain : {1e-3, 0.5, 40.0}) {
    const vec3 src = from_spherical_deg(120, -15, 2.5);
    pipeline pa(s), pb(s);
    frame_result ra, rb;
    pa.process(test::point_source_frame(s, src, 9, 25, 1.0), ra);
    pb.process(test::point_source_frame(s, src, 9, 25, gain), rb);
    float diff = 0;
    for (std::size_t i = 0; i < pa.energies().values.size(); ++i)
      diff = std::max(diff, std::abs(pa.energies().values[i] - pb.energies().values[i]));
    EXPECT_LT(diff, 1e-4f) << "gain " << gain;
    EXPECT_EQ(ra.peak_index, rb.peak_index);
  }
  // Without PHAT the map's shape is kept too (energies are normalised), but a different gain per channel is not
  // invisible: a check that the test could fail.
  settings none = s;
  none.weighting = weighting_kind::none;
  none.noise_reduction = false;  // one frame has no noise history: with noise reduction its map is near 0
  audio_frame f = test::point_source_frame(none, from_spherical_deg(120, -15, 2.5), 9, 25);
  pipeline pa(none), pb(none);
  frame_result ra, rb;
  pa.process(f, ra);
  for (int n = 0; n < f.num_samples; ++n) f.channel(0)[n] *= 5.0f;
  pb.process(f, rb);
  float diff = 0;
  for (std::size_t i = 0; i < pa.energies().values.size(); ++i)
    diff = std::max(diff, std::abs(pa.energies().values[i] - pb.energies().values[i]));
  EXPECT_GT(diff, 1e-2f);
}
