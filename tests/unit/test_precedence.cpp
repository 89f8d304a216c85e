// SPDX-License-Identifier: MIT
// Precedence for impulsive sounds (detect/precedence.hpp): a sharp onset holds its position through the decay
// that follows, for at most 0.25 s; a sound that goes on, or a new one, ends the hold.
#include <gtest/gtest.h>

#include <limits>
#include <vector>

#include "earshot/detect/precedence.hpp"
#include "support.hpp"

namespace earshot::test {
namespace {

struct step {
  double energy;
  vec3 position;
};

// Feeds (energy, position) frames, all active; returns the positions reported.
std::vector<vec3> run(precedence_hold& h, const std::vector<step>& frames) {
  std::vector<vec3> out;
  for (const auto& f : frames) {
    vec3 p = f.position;
    int index = 0;
    h.process(f.energy, true, p, index);
    out.push_back(p);
  }
  return out;
}

const vec3 slam{1, 0, 0}, wall{0, 1, 0}, other{0, 0, 1};

bool same(vec3 a, vec3 b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

TEST(precedence, a_slam_is_held_through_its_decay_for_a_quarter_second) {
  precedence_hold h(config("roman.conf"));  // 50 ms hops: 5 frames
  // Quiet, the onset (30 dB up), then a decay whose maxima point at a wall image, longer than 0.25 s.
  const auto out = run(h, {{1e-3, other},
                           {1e-3, other},
                           {1.0, slam},
                           {0.5, wall},
                           {0.25, wall},
                           {0.12, wall},
                           {0.06, wall},
                           {0.03, wall},
                           {0.015, wall}});
  EXPECT_TRUE(same(out[1], other));
  EXPECT_TRUE(same(out[2], slam));
  for (int i = 3; i <= 7; ++i) EXPECT_TRUE(same(out[static_cast<std::size_t>(i)], slam)) << "frame " << i;
  EXPECT_TRUE(same(out[8], wall)) << "held longer than 0.25 s";
}

TEST(precedence, a_rising_second_frame_moves_the_hold_and_a_sound_that_goes_on_ends_it) {
  precedence_hold h(config("roman.conf"));
  // Onset on the first window's edge: the next frame is louder and better centred: the hold moves there.
  auto out = run(h, {{1e-3, other}, {1e-3, other}, {0.3, wall}, {1.0, slam}, {0.5, wall}});
  EXPECT_TRUE(same(out[2], wall));
  EXPECT_TRUE(same(out[3], slam));
  EXPECT_TRUE(same(out[4], slam));
  // A word after a pause: the onset, then the level holds: nothing is held.
  precedence_hold g(config("roman.conf"));
  out = run(g, {{1e-3, other}, {1e-3, other}, {1.0, slam}, {0.6, wall}, {0.9, wall}, {0.5, wall}});
  EXPECT_TRUE(same(out[3], slam));  // decaying: held
  EXPECT_TRUE(same(out[4], wall));  // rose again: the hold ends
  EXPECT_TRUE(same(out[5], wall));  // and stays ended
  // No onset (a steady rise of a few dB): nothing is held.
  precedence_hold q(config("roman.conf"));
  out = run(q, {{0.5, other}, {0.6, other}, {1.0, slam}, {0.5, wall}});
  EXPECT_TRUE(same(out[3], wall));
  // Bad energy never holds and never crashes.
  vec3 p = wall;
  int index = 3;
  EXPECT_FALSE(q.process(std::numeric_limits<double>::quiet_NaN(), true, p, index));
  EXPECT_TRUE(same(p, wall));
  EXPECT_EQ(index, 3);
}

}  // namespace
}  // namespace earshot::test
