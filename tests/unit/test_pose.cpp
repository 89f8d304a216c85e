// SPDX-License-Identifier: MIT
// Tests of the array pose (core/geometry.hpp pose): the rotation R = Rz(yaw) Ry(pitch) Rx(roll) and the
// translation, and the "world" objects frame_json() adds with a pose (docs/output.md).
#include <gtest/gtest.h>

#include <cmath>

#include "earshot/core/geometry.hpp"
#include "earshot/io/json_lines.hpp"

using namespace earshot;

namespace {

void expect_near(vec3 a, vec3 b, double tol) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

}  // namespace

TEST(pose, the_default_and_zero_angles_are_the_identity) {
  const vec3 p{0.3, -1.2, 2.5};
  expect_near(pose{}.to_world(p), p, 0.0);
  expect_near(pose::from_euler_deg({}, 0, 0, 0).to_world(p), p, 0.0);
  expect_near(pose::from_euler_deg({1, 2, 3}, 0, 0, 0).to_world(p), p + vec3{1, 2, 3}, 1e-15);
}

TEST(pose, each_angle_turns_by_the_right_hand_rule) {
  // yaw 90: x -> y (as azimuth grows), y -> -x; z stays.
  const pose yaw = pose::from_euler_deg({}, 90, 0, 0);
  expect_near(yaw.to_world({1, 0, 0}), {0, 1, 0}, 1e-15);
  expect_near(yaw.to_world({0, 1, 0}), {-1, 0, 0}, 1e-15);
  expect_near(yaw.to_world({0, 0, 1}), {0, 0, 1}, 1e-15);
  EXPECT_NEAR(azimuth_deg(pose::from_euler_deg({}, 30, 0, 0).to_world(from_spherical_deg(20, 0, 1))), 50.0, 1e-12);
  // pitch 90 about y: z -> x, x -> -z.
  const pose pitch = pose::from_euler_deg({}, 0, 90, 0);
  expect_near(pitch.to_world({0, 0, 1}), {1, 0, 0}, 1e-15);
  expect_near(pitch.to_world({1, 0, 0}), {0, 0, -1}, 1e-15);
  // roll 90 about x: y -> z.
  expect_near(pose::from_euler_deg({}, 0, 0, 90).to_world({0, 1, 0}), {0, 0, 1}, 1e-15);
}

TEST(pose, a_general_pose_matches_the_hand_computed_value) {
  // yaw 90, pitch 90, roll 0: R = Rz(90) Ry(90) = [[0,-1,0],[1,0,0],[0,0,1]] [[0,0,1],[0,1,0],[-1,0,0]]
  //                                            = [[0,-1,0],[0,0,1],[-1,0,0]].
  // p = (1, 2, 3): R p = (-2, 3, -1); plus t = (1, 2, 1.2): (-1, 5, 0.2).
  expect_near(pose::from_euler_deg({1, 2, 1.2}, 90, 90, 0).to_world({1, 2, 3}), {-1, 5, 0.2}, 1e-14);
  // The order matters: intrinsic z-y'-x''. Roll 90 after yaw 90: y -> z as the last turn, then the others:
  // Rz(90) Rx(90) (0,1,0) = Rz(90) (0,0,1) = (0,0,1).
  expect_near(pose::from_euler_deg({}, 90, 0, 90).to_world({0, 1, 0}), {0, 0, 1}, 1e-15);
  // yaw 30, pitch 0 (the contract's example): (1, 0, 0) -> (cos 30, sin 30, 0) + (1, 2, 1.2).
  expect_near(pose::from_euler_deg({1, 2, 1.2}, 30, 0, 0).to_world({1, 0, 0}), {1 + std::sqrt(3.0) / 2, 2.5, 1.2},
              1e-14);
}

TEST(pose, the_rotation_is_orthonormal_and_proper) {
  for (const double yaw : {-170.0, 0.0, 30.0, 359.0})
    for (const double pitch : {-80.0, 0.0, 12.5, 200.0})
      for (const double roll : {-360.0, 7.0, 95.0}) {
        const pose q = pose::from_euler_deg({4, 5, 6}, yaw, pitch, roll);
        const auto& r = q.rotation;
        for (int i = 0; i < 3; ++i)
          for (int k = 0; k < 3; ++k)
            EXPECT_NEAR(dot(r[static_cast<std::size_t>(i)], r[static_cast<std::size_t>(k)]), i == k ? 1.0 : 0.0, 1e-14);
        EXPECT_NEAR(dot(cross(r[0], r[1]), r[2]), 1.0, 1e-14) << "a rotation, not a reflection";
        // Distances between points are kept.
        const vec3 a{0.1, 2, -3}, b{-1, 0.5, 0.25};
        EXPECT_NEAR(norm(q.to_world(a) - q.to_world(b)), norm(a - b), 1e-13);
      }
}

TEST(pose, frame_json_adds_world_objects_only_with_a_pose) {
  frame_result r;
  r.peak = located_point::at({1, 0, 0});
  r.refined = located_point::at({0, 2, 0});
  r.has_estimate = true;
  r.estimate = located_point::at({0, 0, 3});
  r.tracks.count = 1;
  r.tracks.items[0].id = 1;
  r.tracks.items[0].position = located_point::at({0.5, 0.5, 0});
  const nlohmann::json plain = frame_json(r, nullptr);
  EXPECT_EQ(json_line_text(plain).find("world"), std::string::npos);
  EXPECT_EQ(frame_json(r, nullptr, nullptr), plain);

  const pose q = pose::from_euler_deg({1, 2, 1.2}, 90, 0, 0);
  const nlohmann::json j = frame_json(r, nullptr, &q);
  const auto world = [](const nlohmann::json& o) {
    return vec3{o["world"]["x"].get<double>(), o["world"]["y"].get<double>(), o["world"]["z"].get<double>()};
  };
  expect_near(world(j["peak"]), {1, 3, 1.2}, 1e-12);
  expect_near(world(j["refined"]), {-1, 2, 1.2}, 1e-12);
  expect_near(world(j["estimate"]), {1, 2, 4.2}, 1e-12);
  expect_near(world(j["tracks"][0]), {0.5, 2.5, 1.2}, 1e-12);
  // Rounded like the other positions, to 0.1 mm.
  const pose odd = pose::from_euler_deg({1.0 / 3.0, 0, 0}, 0, 0, 0);
  EXPECT_EQ(frame_json(r, nullptr, &odd)["peak"]["world"]["x"].get<double>(), round_to(1 + 1.0 / 3.0, 1e-4));
  // The rest of the line is the same as without a pose.
  nlohmann::json stripped = j;
  for (const char* k : {"peak", "refined", "estimate"}) stripped[k].erase("world");
  stripped["tracks"][0].erase("world");
  EXPECT_EQ(stripped, plain);
  // No estimate: still null.
  r.has_estimate = false;
  EXPECT_TRUE(frame_json(r, nullptr, &q)["estimate"].is_null());
}
