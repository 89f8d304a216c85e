// SPDX-License-Identifier: MIT
// The scene suite's choice of scoring mode (eval/suite.hpp): planar horizontal arrays are scored by azimuth.
#include <gtest/gtest.h>

#include "earshot/config/settings.hpp"
#include "earshot/eval/suite.hpp"

namespace {

using namespace earshot;

settings config(const std::string& name) { return load_settings(std::string(EARSHOT_SOURCE_DIR) + "/configs/" + name); }

TEST(eval_suite, planar_horizontal_arrays_are_recognised) {
  EXPECT_TRUE(eval::planar_horizontal(config("circle6.conf")));
  EXPECT_FALSE(eval::planar_horizontal(config("roman.conf")));
  EXPECT_FALSE(eval::planar_horizontal(config("tetra4.conf")));
  EXPECT_FALSE(eval::planar_horizontal(config("cube8.conf")));
  settings s = config("circle6.conf");
  s.mic_positions_m[0].z += 0.01;  // 1 cm out of the plane: no longer ambiguous
  EXPECT_FALSE(eval::planar_horizontal(s));
}

}  // namespace
