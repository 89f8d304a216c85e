// SPDX-License-Identifier: MIT
// Post-processing on hand-made maps: peak, activity detector, the paper's two-step average, sector maps (eq. 6).
#include <gtest/gtest.h>

#include "earshot/beam/peak.hpp"
#include "earshot/detect/activity.hpp"
#include "earshot/reduce/sector_maps.hpp"
#include "earshot/reduce/two_step_average.hpp"
#include "support.hpp"

using namespace earshot;

namespace {
settings small() {
  settings s = test::config("roman.conf");
  s.recursion_depth = 2;
  return s;
}
}  // namespace

TEST(post, peak_finds_the_maximum) {
  energy_map m(10);
  m.values = {0.1f, 0.5f, -0.2f, 0.7f, 0.69f, 0, 0, 0, 0, 0};
  const auto p = find_peak(m);
  EXPECT_EQ(p.index, 3u);
  EXPECT_FLOAT_EQ(p.energy, 0.7f);
}

TEST(post, two_step_average_is_null_until_n_frames_then_weights_the_l_best) {
  settings s = small();
  s.average_frames = 3;
  s.average_points = 2;
  const sphere_grid g(s.radii_m, s.recursion_depth);
  two_step_average avg(s, g);
  energy_map m(g.num_points());
  // Point 5 and its nearest neighbour q are the best two, the third best (point 20) sets the baseline: weights
  // 0.6 - 0.2 and 0.4 - 0.2, so the estimate is (2/3) p5 + (1/3) pq. (Both in one place: points over
  // jump_angle_deg from the best are not averaged, next test.)
  std::size_t q = 0;
  for (std::size_t p = 0; p < g.points_per_sphere(); ++p)  // on point 5's sphere
    if (p != 5 && p != 20 && angle_between_deg(g.points()[p], g.points()[5]) < angle_between_deg(g.points()[q], g.points()[5]))
      q = p;
  ASSERT_LT(angle_between_deg(g.points()[q], g.points()[5]), two_step_average::jump_angle_deg);
  std::fill(m.values.begin(), m.values.end(), 0.0f);
  m.values[5] = 0.6f;
  m.values[q] = 0.4f;
  m.values[20] = 0.2f;
  bool has = true;
  vec3 est;
  avg.process(m, g.points()[find_peak(m).index], activity_result{true, 1.0f, 10.0f, 0.0f}, has, est);
  EXPECT_FALSE(has);
  avg.process(m, g.points()[find_peak(m).index], activity_result{true, 1.0f, 10.0f, 0.0f}, has, est);
  EXPECT_FALSE(has);
  avg.process(m, g.points()[find_peak(m).index], activity_result{true, 1.0f, 10.0f, 0.0f}, has, est);
  ASSERT_TRUE(has);
  const vec3 expected = (2.0 / 3.0) * g.points()[5] + (1.0 / 3.0) * g.points()[q];
  EXPECT_NEAR(norm(est - expected), 0.0, 1e-6);
  // After n frames of another map, the old one is forgotten entirely.
  std::fill(m.values.begin(), m.values.end(), 0.0f);
  m.values[100] = 0.9f;
  m.values[101] = 0.9f;
  m.values[7] = 0.1f;
  for (int i = 0; i < 3; ++i) avg.process(m, g.points()[find_peak(m).index], activity_result{true, 1.0f, 10.0f, 0.0f}, has, est);
  EXPECT_NEAR(norm(est - 0.5 * (g.points()[100] + g.points()[101])), 0.0, 1e-6);
}

namespace {
// Feeds `frames` frames of one map (its strongest point at index `at`, energy 1; `also`, if not `at`, at energy
// `also_energy`) to `avg`; returns the last estimate.
vec3 feed(two_step_average& avg, const sphere_grid& g, std::size_t at, int frames, bool& has, bool active = true,
          std::size_t also = 0, float also_energy = 0.0f) {
  energy_map m(g.num_points());
  std::fill(m.values.begin(), m.values.end(), 0.0f);
  m.values[at] = 1.0f;
  if (also != at) m.values[also] = also_energy;
  vec3 est{};
  for (int i = 0; i < frames; ++i) avg.process(m, g.points()[at], activity_result{active, 1.0f, 10.0f, 0.0f}, has, est);
  return est;
}
}  // namespace

TEST(post, two_step_average_weights_only_the_best_points_own_place) {
  // Two sources in the window, far apart (two talkers, or a talker and a fan): the l best points hold both
  // places, and their weighted mean would be a place between them, where nobody is. Only the points within
  // jump_angle_deg of the best one are averaged; a near neighbour still is.
  settings s = small();
  s.average_frames = 1;
  s.average_points = 3;
  const sphere_grid g(s.radii_m, s.recursion_depth);
  std::size_t far = 0, near = 1;
  for (std::size_t p = 0; p < g.points_per_sphere(); ++p) {
    const double a = angle_between_deg(g.points()[p], g.points()[0]);
    if (a > angle_between_deg(g.points()[far], g.points()[0])) far = p;
    if (p > 0 && a < angle_between_deg(g.points()[near], g.points()[0])) near = p;
  }
  ASSERT_GT(angle_between_deg(g.points()[far], g.points()[0]), two_step_average::jump_angle_deg);
  ASSERT_LT(angle_between_deg(g.points()[near], g.points()[0]), two_step_average::jump_angle_deg);
  energy_map m(g.num_points());
  std::fill(m.values.begin(), m.values.end(), 0.0f);
  m.values[0] = 1.0f;     // weight 1 - 0.1
  m.values[far] = 0.9f;   // the other source: weight 0.8 without the rule
  m.values[near] = 0.4f;  // weight 0.3
  m.values[g.points_per_sphere() + 7] = 0.1f;  // the first point left out: the baseline
  two_step_average avg(s, g);
  bool has = false;
  vec3 est;
  avg.process(m, g.points()[0], activity_result{true, 1.0f, 10.0f, 0.0f}, has, est);
  ASSERT_TRUE(has);
  const vec3 expected = (0.9 / 1.2) * g.points()[0] + (0.3 / 1.2) * g.points()[near];
  EXPECT_NEAR(norm(est - expected), 0.0, 1e-6);
}

TEST(post, two_step_average_follows_a_jump_within_jump_frames_and_not_stray_frames) {
  settings s = small();
  s.average_frames = 20;
  s.average_points = 1;
  const sphere_grid g(s.radii_m, s.recursion_depth);
  std::size_t far = 0;  // the point most opposite point 0
  for (std::size_t p = 0; p < g.num_points(); ++p)
    if (angle_between_deg(g.points()[p], g.points()[0]) > angle_between_deg(g.points()[far], g.points()[0])) far = p;
  constexpr int J = two_step_average::jump_frames, span = two_step_average::jump_span_frames;
  static_assert(span > J);
  bool has = false;
  {
    // Stray frames elsewhere, fewer than jump_frames, do not restart the window.
    two_step_average avg(s, g);
    feed(avg, g, 0, 20, has);
    ASSERT_TRUE(has);
    for (int k = 0; k < 3; ++k) {
      feed(avg, g, far, J - 1, has);
      feed(avg, g, 0, 3, has);
    }
    EXPECT_EQ(avg.restarts(), 0);
    EXPECT_EQ(avg.window(), 20);
    // Inactive frames (a steady fan in a pause) never restart it, however many.
    feed(avg, g, far, 8, has, false);
    EXPECT_EQ(avg.restarts(), 0);
    // Nor do jump_frames active frames spread over more than jump_span_frames. (The eight inactive frames made
    // `far` the estimate; 20 active frames at point 0 restart it there.)
    feed(avg, g, 0, 20, has);
    const auto restarts = avg.restarts();
    for (int k = 0; k < J; ++k) {
      feed(avg, g, far, 1, has);
      feed(avg, g, 0, span / (J - 1), has, false, far, 0.0f);  // inactive, nothing at `far`
    }
    EXPECT_EQ(avg.restarts(), restarts);
    // Nor does a source that sounded there all along, quieter, now heard in the pauses of the louder one: a fan
    // at `far` at 0.5 beside the talker at 0, then active frames with only the fan, at the same level.
    feed(avg, g, 0, 20, has, true, far, 0.5f);
    const auto before_fan = avg.restarts();
    energy_map m(g.num_points());
    std::fill(m.values.begin(), m.values.end(), 0.0f);
    m.values[far] = 0.5f;
    vec3 est{};
    for (int i = 0; i < 2 * J; ++i) avg.process(m, g.points()[far], activity_result{true, 1.0f, 5.0f, 0.0f}, has, est);
    EXPECT_EQ(avg.restarts(), before_fan);
  }
  {
    // A jump to a quieter place restarts it (the source was not sounding there before): energy 0.3 where
    // the window held 1, with inactive frames between the active ones, as in the pauses of speech.
    two_step_average avg(s, g);
    feed(avg, g, 0, 20, has);
    energy_map m(g.num_points());
    std::fill(m.values.begin(), m.values.end(), 0.0f);
    m.values[far] = 0.3f;
    vec3 est{};
    const energy_map quiet(g.num_points());  // an inactive frame: nothing anywhere
    for (int i = 0; i < J; ++i) {
      if (i > 0) avg.process(quiet, g.points()[0], activity_result{false, 0.0f, 1.0f, 0.0f}, has, est);
      avg.process(m, g.points()[far], activity_result{true, 1.0f, 3.0f, 0.0f}, has, est);
    }
    EXPECT_EQ(avg.restarts(), 1);
    EXPECT_EQ(avg.window(), 2 * J - 1);  // from the first of the active frames at the new place
    EXPECT_LT(angle_between_deg(est, g.points()[far]), 1.0);
  }
  two_step_average avg(s, g);
  EXPECT_LT(angle_between_deg(feed(avg, g, 0, 20, has), g.points()[0]), 1.0);
  // A jump: after jump_frames frames at the new place the estimate is there (without the restart, 16 of the 20
  // frames would still hold the old place, and the estimate would stay there for 6 more frames).
  const vec3 est = feed(avg, g, far, two_step_average::jump_frames, has);
  ASSERT_TRUE(has);
  EXPECT_LT(angle_between_deg(est, g.points()[far]), 1.0);
  EXPECT_EQ(avg.restarts(), 1);
  EXPECT_EQ(avg.window(), two_step_average::jump_frames);
  // The window grows back to n and stays there.
  EXPECT_LT(angle_between_deg(feed(avg, g, far, 30, has), g.points()[far]), 1.0);
  EXPECT_EQ(avg.window(), 20);
  EXPECT_EQ(avg.restarts(), 1);
}

TEST(post, activity_needs_a_peak_well_above_noise_and_learns_a_steady_floor) {
  settings s = small();
  s.activity_floor_window_s = 2.0;  // 40 frames
  activity_detector d(s);
  activity_result r;
  d.process(0.03f, 0.01f, r);  // snr 3: noise
  EXPECT_FALSE(r.active);
  EXPECT_LT(r.probability, 0.2f);
  d.process(0.5f, 0.01f, r);  // snr 50
  EXPECT_TRUE(r.active);
  EXPECT_GT(r.probability, 0.9f);
  // A sound that never stops becomes the floor once the window has filled: it no longer counts as active.
  for (int i = 0; i < 39; ++i) {
    d.process(0.2f, 0.01f, r);
    EXPECT_TRUE(r.active) << i;
  }
  for (int i = 0; i < 10; ++i) d.process(0.2f, 0.01f, r);
  EXPECT_FALSE(r.active);
  EXPECT_GT(r.floor, 10.0f);
  // Something clearly above that floor is active again.
  d.process(0.5f, 0.01f, r);
  EXPECT_TRUE(r.active);
  // Zero noise sigma (digital silence) is never active and never NaN.
  d.process(0.0f, 0.0f, r);
  EXPECT_FALSE(r.active);
  EXPECT_TRUE(std::isfinite(r.probability));
}

TEST(post, sector_cells_of_known_positions) {
  const settings s = test::config("roman.conf");
  const sphere_grid g(s.radii_m, 1);
  const sector_mapper m(s, g);
  int layer, sector, field;
  m.cell_of(from_spherical_deg(0, 0, 1.0), layer, sector, field);
  EXPECT_EQ(sector, 0);
  EXPECT_EQ(layer, 0);
  EXPECT_EQ(field, 2);  // 0.95 m field: borders 0.5, 0.8, 1.475, 5
  m.cell_of(from_spherical_deg(4.9, 0, 0.4), layer, sector, field);
  EXPECT_EQ(sector, 0);
  EXPECT_EQ(field, 0);
  m.cell_of(from_spherical_deg(5.1, 0, 0.7), layer, sector, field);
  EXPECT_EQ(sector, 1);
  EXPECT_EQ(field, 1);
  m.cell_of(from_spherical_deg(-90, 0, 3.0), layer, sector, field);
  EXPECT_EQ(sector, 27);  // -90 degrees = 270: sector 27 of 36
  EXPECT_EQ(field, 3);
  m.cell_of(from_spherical_deg(180, 0, 10.0), layer, sector, field);
  EXPECT_EQ(sector, 18);
  EXPECT_EQ(field, 4);
  m.cell_of({1.0, 0.0, 0.45}, layer, sector, field);
  EXPECT_EQ(layer, 1);  // heights 0, +0.5, -0.5: nearest is +0.5
  m.cell_of({1.0, 0.0, -0.3}, layer, sector, field);
  EXPECT_EQ(layer, 2);
}

TEST(post, sector_map_follows_eq6_and_stays_in_0_1) {
  settings s = test::config("roman.conf");
  s.sector_alpha = 0.5;
  const sphere_grid g(s.radii_m, 2);
  sector_mapper m(s, g);
  energy_map e(g.num_points());
  std::fill(e.values.begin(), e.values.end(), 0.0f);
  // One bright point: its cell averages to the maximum, so after normalisation it is 1 in this frame.
  const std::size_t bright = 3 * g.points_per_sphere() + 10;
  e.values[bright] = 1.0f;
  int layer, sector, field;
  m.cell_of(g.points()[bright], layer, sector, field);
  const std::size_t c = m.cell_index(layer, sector, field);
  m.process(e, 1.0f);
  EXPECT_FLOAT_EQ(m.values()[c], 0.5f);  // 0 * (1 - a) + 1 * a
  m.process(e, 1.0f);
  EXPECT_FLOAT_EQ(m.values()[c], 0.75f);
  // Inactive frames decay the map: v (1 - a).
  m.process(e, 0.0f);
  EXPECT_FLOAT_EQ(m.values()[c], 0.375f);
  for (float v : m.values()) EXPECT_TRUE(v >= 0.0f && v <= 1.0f);
}
