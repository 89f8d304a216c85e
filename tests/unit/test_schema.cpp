// SPDX-License-Identifier: MIT
// Tests of the one schema checker (config/schema.hpp) and the one diagnostics collector (core/diagnostics.hpp):
// a config and a scene with the same mistake get the same wording, and a file with very many problems gives a
// capped list.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "earshot/config/schema.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/config/tree.hpp"
#include "earshot/core/diagnostics.hpp"
#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"

namespace {

using earshot::diagnostic;
using earshot::diagnostics;
using earshot::input_error;
namespace config = earshot::config;

// Four microphones and two radii, valid; the tests append one line (line 15) or replace one substring.
const std::string conf_text =
    "jack{\n"
    "  max_number_of_channel: 4\n"
    "  capture_buffer_size: 4096\n"
    "  sample_rate: 48000\n"
    "  micro_1{ posx: 0.1 posy: 0 posz: 0 }\n"
    "  micro_2{ posx: -0.1 posy: 0 posz: 0 }\n"
    "  micro_3{ posx: 0 posy: 0.1 posz: 0 }\n"
    "  micro_4{ posx: 0 posy: 0 posz: 0.1 }\n"
    "}\n"
    "refinement_count{\n"
    "  refinement_distance_count: 2\n"
    "  refinement_distance_1{ refinement_distance: 0.5 }\n"
    "  refinement_distance_2{ refinement_distance: 2 }\n"
    "}\n";

// One source at one position, valid; the tests append entries inside scene{ (line 2) or replace a substring.
const std::string scene_text =
    "scene{\n"
    "  duration: 2\n"
    "  source_1{ signal: white position_1{ x: 1 y: 0 z: 0 } }\n"
    "}\n";

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos) {
    ADD_FAILURE() << "test bug: '" << from << "' not in the text";
    return text;
  }
  return text.replace(at, from.size(), to);
}

std::vector<diagnostic> config_problems(const std::string& text) {
  try {
    (void)earshot::settings_from_tree(config::parse_text(text, "t.conf"), "t.conf");
  } catch (const input_error& e) {
    return e.problems();
  }
  ADD_FAILURE() << "expected an input_error for:\n" << text;
  return {};
}

std::vector<diagnostic> scene_problems(const std::string& text) {
  try {
    (void)earshot::sim::scene_from_tree(config::parse_text(text, "t.scene"), "t.scene");
  } catch (const input_error& e) {
    return e.problems();
  }
  ADD_FAILURE() << "expected an input_error for:\n" << text;
  return {};
}

std::string dump(const std::vector<diagnostic>& ps) {
  std::string s;
  for (const auto& p : ps) s += "  " + p.to_string() + "\n";
  return s;
}

// The one problem of a file, as a line.
std::string only(const std::vector<diagnostic>& ps) {
  EXPECT_EQ(ps.size(), 1u) << dump(ps);
  return ps.empty() ? std::string() : ps.front().to_string();
}

TEST(schema, both_the_valid_texts_are_valid) {
  EXPECT_NO_THROW((void)earshot::settings_from_tree(config::parse_text(conf_text, "t.conf"), "t.conf"));
  EXPECT_NO_THROW((void)earshot::sim::scene_from_tree(config::parse_text(scene_text, "t.scene"), "t.scene"));
}

TEST(schema, duplicate_key_has_one_wording) {
  EXPECT_EQ(only(config_problems(replaced(conf_text, "posx: 0.1 posy", "posx: 0.1 posx: 0.2 posy"))),
            "t.conf:5:22: jack.micro_1.posx = 0.2: duplicate key 'posx' in jack.micro_1 (first given at line 5, "
            "column 12)");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "x: 1 y", "x: 1 x: 2 y"))),
            "t.scene:3:44: scene.source_1.position_1.x = 2: duplicate key 'x' in scene.source_1.position_1 (first "
            "given at line 3, column 39)");
  // Blocks likewise.
  EXPECT_EQ(only(config_problems(conf_text + "grid{ }\ngrid{ }\n")),
            "t.conf:16:1: grid: duplicate block 'grid' at the top level (first given at line 15, column 1)");
  EXPECT_EQ(only(scene_problems(scene_text + "scene{ }\n")),
            "t.scene:5:1: scene: duplicate block 'scene' at the top level (first given at line 1, column 1)");
}

TEST(schema, unknown_key_has_one_wording_with_the_nearest_name) {
  EXPECT_EQ(only(config_problems(conf_text + "grid{ recursion_dept: 3 }\n")),
            "t.conf:15:7: grid.recursion_dept = 3: unknown key 'recursion_dept' in grid; did you mean "
            "'recursion_depth'?");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "duration: 2", "duraton: 2"))),
            "t.scene:2:3: scene.duraton = 2: unknown key 'duraton' in scene; did you mean 'duration'?");
  // Without a near name, the names known there are listed.
  EXPECT_EQ(only(config_problems(conf_text + "grid{ colour: 3 }\n")),
            "t.conf:15:7: grid.colour = 3: unknown key 'colour' in grid; known here: recursion_depth");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "duration: 2", "duration: 2 colour: 3"))),
            "t.scene:2:15: scene.colour = 3: unknown key 'colour' in scene; known here: duration, seed, snr_db, "
            "room, diffuse, source_N");
  // A misspelt numbered name is offered with its own number.
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "position_1{", "positon_1{"))),
            "t.scene:3:27: scene.source_1.positon_1: unknown block 'positon_1' in scene.source_1; did you mean "
            "'position_1'?");
}

TEST(schema, leading_zeros_in_numbered_names_are_refused_alike) {
  // One rule for configs and scenes: micro_01 is not micro_1; the message names the spelling to write, and the
  // entry it stands for is not reported missing on top of it.
  EXPECT_EQ(only(config_problems(replaced(conf_text, "micro_2{", "micro_02{"))),
            "t.conf:6:3: jack.micro_02: 'micro_02': numbered names have no leading zeros; write 'micro_2'");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "source_1{", "source_01{"))),
            "t.scene:3:3: scene.source_01: 'source_01': numbered names have no leading zeros; write 'source_1'");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "position_1{", "position_01{"))),
            "t.scene:3:27: scene.source_1.position_01: 'position_01': numbered names have no leading zeros; write "
            "'position_1'");
  // And both count from 1.
  const auto zero = config_problems(replaced(conf_text, "micro_1{", "micro_0{"));
  ASSERT_EQ(zero.size(), 2u) << dump(zero);  // and micro_1 is missing
  EXPECT_EQ(zero[1].to_string(), "t.conf:5:3: jack.micro_0: 'micro_0': numbering starts at 1");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "source_1{", "source_0{"))),
            "t.scene:3:3: scene.source_0: 'source_0': numbering starts at 1");
  EXPECT_EQ(config::numbered_index("micro_12", "micro_"), 12);
  EXPECT_FALSE(config::numbered_index("micro_012", "micro_"));
  EXPECT_FALSE(config::numbered_index("micro_0", "micro_"));
  EXPECT_FALSE(config::numbered_index("micro_", "micro_"));
}

TEST(schema, out_of_range_and_wrong_types_have_one_wording) {
  EXPECT_EQ(only(config_problems(conf_text + "grid{ recursion_depth: 7 }\n")),
            "t.conf:15:24: grid.recursion_depth = 7: out of range; expected icosahedron subdivisions, an integer in "
            "[0, 6]");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "duration: 2", "duration: 0"))),
            "t.scene:2:13: scene.duration = 0: out of range; expected a duration in s, > 0 and <= 3600");
  EXPECT_EQ(only(config_problems(conf_text + "grid{ recursion_depth: deep }\n")),
            "t.conf:15:24: grid.recursion_depth = deep: not a number; expected icosahedron subdivisions, an integer "
            "in [0, 6]");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "duration: 2", "duration: long"))),
            "t.scene:2:13: scene.duration = long: not a number; expected a duration in s, > 0 and <= 3600");
  EXPECT_EQ(only(config_problems(conf_text + "grid{ recursion_depth: 2.5 }\n")),
            "t.conf:15:24: grid.recursion_depth = 2.5: not an integer; expected icosahedron subdivisions, an integer "
            "in [0, 6]");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "duration: 2", "duration: 2 diffuse{ directions: 2.5 }"))),
            "t.scene:2:36: scene.diffuse.directions = 2.5: not an integer; expected a whole number in [1, 4096]");
  // A key written as a block, and the reverse.
  EXPECT_EQ(only(config_problems(conf_text + "grid{ recursion_depth{ } }\n")),
            "t.conf:15:7: grid.recursion_depth: 'recursion_depth' is a key: write 'recursion_depth: VALUE', not a "
            "block");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "duration: 2", "duration{ }"))),
            "t.scene:2:3: scene.duration: 'duration' is a key: write 'duration: VALUE', not a block");
  EXPECT_EQ(only(config_problems(conf_text + "grid: 4\n")),
            "t.conf:15:1: grid = 4: 'grid' must be a block, grid{ ... }, not a key with a value");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "duration: 2", "room: 4"))),
            "t.scene:2:3: scene.room = 4: 'room' must be a block, room{ ... }, not a key with a value");
  // A word out of a set.
  EXPECT_EQ(only(config_problems(conf_text + "beamformer{ domain: tme }\n")),
            "t.conf:15:21: beamformer.domain = tme: expected one of: frequency, time; did you mean 'time'?");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, "signal: white", "signal: whte"))),
            "t.scene:3:21: scene.source_1.signal = whte: expected one of: white, pink, tone, speech, file, fan, slam, "
            "tts; did you mean 'white'?");
}

TEST(schema, missing_required_entries_have_one_wording) {
  EXPECT_EQ(only(config_problems(replaced(conf_text, " posz: 0 }\n  micro_2", " }\n  micro_2"))),
            "t.conf:5:3: jack.micro_1.posz: missing required key 'posz' in jack.micro_1; expected a coordinate in "
            "metres (a finite number)");
  EXPECT_EQ(only(scene_problems(replaced(scene_text, " z: 0 }", " }"))),
            "t.scene:3:27: scene.source_1.position_1.z: missing required key 'z' in scene.source_1.position_1; "
            "expected a coordinate in m (array frame, z up)");
  // A required top-level block has no place in the file.
  const auto no_scene = scene_problems("");
  ASSERT_EQ(no_scene.size(), 1u) << dump(no_scene);
  EXPECT_EQ(no_scene[0].line, 0);
  EXPECT_EQ(no_scene[0].message.rfind("missing required block 'scene{ ... }'", 0), 0u) << no_scene[0].message;
}

TEST(diagnostics, keeps_the_first_problems_of_the_file_and_counts_the_rest) {
  diagnostics d("f.conf", 3);
  // Added out of file order: the kept ones are still the first three by place.
  for (int line : {9, 2, 7, 1, 8, 3, 5}) d.add(line, 1, "k", "v", "problem on line " + std::to_string(line));
  d.add(0, 0, "", "", "no place");  // placeless ones sort after every line
  EXPECT_EQ(d.count(), 8u);
  const auto ps = d.take();
  ASSERT_EQ(ps.size(), 4u);
  EXPECT_EQ(ps[0].line, 1);
  EXPECT_EQ(ps[1].line, 2);
  EXPECT_EQ(ps[2].line, 3);
  EXPECT_EQ(ps[3].to_string(), "f.conf: ... and 5 more problems");
  EXPECT_TRUE(d.empty());
  EXPECT_NO_THROW(d.throw_if_any());
}

TEST(diagnostics, shortens_long_values_and_fills_in_the_file) {
  diagnostics d("f.conf");
  d.add(diagnostic{"", 1, 2, "k", std::string(500, 'x'), "too long"});
  const auto ps = d.take();
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0].file, "f.conf");
  EXPECT_EQ(ps[0].value.size(), diagnostics::max_value_chars);
  EXPECT_EQ(ps[0].value.substr(ps[0].value.size() - 3), "...");
}

TEST(diagnostics, a_garbage_file_gives_a_capped_list) {
  // 100000 lines of stray characters: one syntax problem each, of which 50 are listed.
  std::string garbage;
  for (int i = 0; i < 100000; ++i) garbage += "= ; @\n";
  try {
    (void)config::parse_text(garbage, "junk.conf");
    FAIL() << "expected an input_error";
  } catch (const input_error& e) {
    const auto& ps = e.problems();
    ASSERT_EQ(ps.size(), diagnostics::default_limit + 1);
    EXPECT_EQ(ps[0].line, 1);
    EXPECT_EQ(ps[diagnostics::default_limit - 1].line, 17);  // three problems a line
    EXPECT_EQ(ps.back().message, "... and 299950 more problems");
  }
  // A scene or config with many value problems is capped the same way.
  std::string sources = "scene{\n";
  for (int i = 1; i <= 80; ++i) sources += "  source_" + std::to_string(i) + "{ signal: noise position_1{ x: 1 } }\n";
  sources += "}\n";
  const auto ps = scene_problems(sources);
  ASSERT_EQ(ps.size(), diagnostics::default_limit + 1) << dump(ps);
  EXPECT_EQ(ps.back().message, "... and 190 more problems");
}

}  // namespace
