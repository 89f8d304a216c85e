// SPDX-License-Identifier: MIT
// The mirror ambiguity of flat and straight arrays (core/fold.hpp): the shape found from the microphones, the
// half each `hemisphere` assumes, and that a fold never changes what the array can measure (every microphone's
// distance to the point stays the same, so every delay does).
#include <gtest/gtest.h>

#include <stdexcept>
#include <vector>

#include "earshot/core/fold.hpp"

using namespace earshot;

namespace {

std::vector<vec3> square_on_table() { return {{0.032, 0, 0}, {0, 0.032, 0}, {-0.032, 0, 0}, {0, -0.032, 0}}; }
std::vector<vec3> line_across() { return {{0, -0.03, 0}, {0, -0.01, 0}, {0, 0.01, 0}, {0, 0.03, 0}}; }
std::vector<vec3> tetrahedron() {
  return {{0.05, 0.05, 0.05}, {-0.05, -0.05, 0.05}, {-0.05, 0.05, -0.05}, {0.05, -0.05, -0.05}};
}

void expect_same_delays(const std::vector<vec3>& mics, vec3 p, vec3 q) {
  for (const auto& m : mics) EXPECT_NEAR(norm(p - m), norm(q - m), 1e-9);
}

}  // namespace

TEST(fold, shapes_of_arrays) {
  vec3 c, a;
  EXPECT_EQ(ambiguity_fold::shape_of(square_on_table(), c, a), array_shape::planar);
  EXPECT_NEAR(std::abs(a.z), 1.0, 1e-12);
  EXPECT_EQ(ambiguity_fold::shape_of(line_across(), c, a), array_shape::linear);
  EXPECT_NEAR(std::abs(a.y), 1.0, 1e-12);
  EXPECT_EQ(ambiguity_fold::shape_of(tetrahedron(), c, a), array_shape::spatial);
  // Half a millimetre off the plane is still flat (the limit is 1 mm); 2 mm is not.
  auto bent = square_on_table();
  bent[1].z = 0.0005;
  EXPECT_EQ(ambiguity_fold::shape_of(bent, c, a), array_shape::planar);
  bent[1].z = 0.002;
  EXPECT_EQ(ambiguity_fold::shape_of(bent, c, a), array_shape::spatial);
}

TEST(fold, planar_array_reports_the_upper_half_by_default) {
  const ambiguity_fold f(square_on_table(), "auto");
  EXPECT_TRUE(f.folds());
  EXPECT_EQ(f.assumed(), "upper");
  const vec3 below{1.0, 0.5, -0.7}, above{1.0, 0.5, 0.7};
  const vec3 folded = f.apply(below);
  EXPECT_NEAR(folded.x, above.x, 1e-12);
  EXPECT_NEAR(folded.y, above.y, 1e-12);
  EXPECT_NEAR(folded.z, above.z, 1e-12);
  expect_same_delays(square_on_table(), below, folded);
  const vec3 kept = f.apply(above);  // already in the half: unchanged
  EXPECT_EQ(kept.z, above.z);
  const ambiguity_fold down(square_on_table(), "lower");
  EXPECT_LT(down.apply(above).z, 0.0);
  const ambiguity_fold off(square_on_table(), "none");
  EXPECT_FALSE(off.folds());
  EXPECT_EQ(off.apply(below).z, below.z);
}

TEST(fold, vertical_planar_array_takes_the_front_and_rejects_up) {
  const std::vector<vec3> wall = {{0, 0.03, 0.03}, {0, -0.03, 0.03}, {0, 0.03, -0.03}, {0, -0.03, -0.03}};
  const ambiguity_fold f(wall, "auto");
  EXPECT_EQ(f.assumed(), "front");
  EXPECT_GT(f.apply({-2.0, 0.3, 0.1}).x, 0.0);
  expect_same_delays(wall, {-2.0, 0.3, 0.1}, f.apply({-2.0, 0.3, 0.1}));
  EXPECT_THROW(ambiguity_fold(wall, "upper"), std::invalid_argument);
}

TEST(fold, linear_array_reports_the_front_half_plane) {
  const ambiguity_fold f(line_across(), "auto");
  EXPECT_EQ(f.assumed(), "front");
  // Any point of the circle about the line maps to the one in front, at the line's height, same axis angle.
  for (const vec3 p : {vec3{-1.0, 0.4, 0.0}, vec3{0.0, 0.4, 1.0}, vec3{0.6, 0.4, -0.8}}) {
    const vec3 q = f.apply(p);
    EXPECT_GE(q.x, 0.0);
    EXPECT_NEAR(q.z, 0.0, 1e-12);
    EXPECT_NEAR(q.y, p.y, 1e-12);
    expect_same_delays(line_across(), p, q);
  }
  EXPECT_THROW(ambiguity_fold(line_across(), "left"), std::invalid_argument);  // left is along the line
  const ambiguity_fold up(line_across(), "upper");
  EXPECT_NEAR(up.apply({-1.0, 0.4, 0.0}).z, 1.0, 1e-12);
}

TEST(fold, spatial_array_is_never_folded) {
  const ambiguity_fold f(tetrahedron(), "upper");
  EXPECT_FALSE(f.folds());
  EXPECT_EQ(f.assumed(), "none");
  EXPECT_EQ(f.apply({0.3, 0.2, -1.0}).z, -1.0);
}
