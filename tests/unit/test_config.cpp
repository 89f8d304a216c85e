// SPDX-License-Identifier: MIT
// Tests of the config layer: the brace-syntax parser, settings_from_tree's validation and its diagnostics, the
// shipped configs, the to_config_text round trip, and the schema checker and diagnostics shared with scenes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "earshot/config/schema.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/config/tree.hpp"
#include "earshot/core/diagnostics.hpp"
#include "earshot/core/error.hpp"
#include "earshot/core/fold.hpp"
#include "earshot/sim/scene.hpp"

#ifndef EARSHOT_SOURCE_DIR
#define EARSHOT_SOURCE_DIR "."
#endif

namespace {

using earshot::diagnostic;
using earshot::diagnostics;
using earshot::input_error;
using earshot::settings;
using earshot::vec3;
namespace config = earshot::config;

std::string source_path(const std::string& rel) { return std::string(EARSHOT_SOURCE_DIR) + "/" + rel; }

// Four microphones, two radii; every test below edits one line of it, so line numbers stay put.
const std::string base_text =
    "jack{\n"                                                // 1
    "  max_number_of_channel: 4\n"                           // 2
    "  capture_buffer_size: 4096\n"                          // 3
    "  sample_rate: 48000\n"                                 // 4
    "  micro_1{ posx: 0.1 posy: 0 posz: 0 }\n"               // 5
    "  micro_2{ posx: -0.1 posy: 0 posz: 0 }\n"              // 6
    "  micro_3{ posx: 0 posy: 0.1 posz: 0 }\n"               // 7
    "  micro_4{ posx: 0 posy: 0 posz: 0.1 }\n"               // 8
    "}\n"                                                    // 9
    "refinement_count{\n"                                    // 10
    "  refinement_distance_count: 2\n"                       // 11
    "  refinement_distance_1{ refinement_distance: 0.5 }\n"  // 12
    "  refinement_distance_2{ refinement_distance: 2 }\n"    // 13
    "}\n";                                                   // 14

// base_text with one exact substring replaced (which must be there).
std::string edit(const std::string& from, const std::string& to, std::string text = base_text) {
  const auto at = text.find(from);
  if (at == std::string::npos) {
    ADD_FAILURE() << "test bug: '" << from << "' not in the text";
    return text;
  }
  return text.replace(at, from.size(), to);
}

settings load_text(const std::string& text) {
  return earshot::settings_from_tree(config::parse_text(text, "t.conf"), "t.conf");
}

// The problems of a text that must be rejected (by the parser or by validation).
std::vector<diagnostic> problems_of(const std::string& text) {
  try {
    load_text(text);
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

// The diagnostic for key_path; fails the test if there is none.
diagnostic problem_at(const std::vector<diagnostic>& ps, const std::string& key_path) {
  for (const auto& p : ps)
    if (p.key_path == key_path) return p;
  ADD_FAILURE() << "no diagnostic for '" << key_path << "' among:\n" << dump(ps);
  return {};
}

void expect_problem(const std::vector<diagnostic>& ps, int line, int column, const std::string& key_path,
                    const std::string& value, const std::string& message_part) {
  const diagnostic d = problem_at(ps, key_path);
  EXPECT_EQ(d.file, "t.conf") << d.to_string();
  EXPECT_EQ(d.line, line) << d.to_string();
  EXPECT_EQ(d.column, column) << d.to_string();
  EXPECT_EQ(d.value, value) << d.to_string();
  EXPECT_NE(d.message.find(message_part), std::string::npos)
      << "message '" << d.message << "' lacks '" << message_part << "'";
}

bool same_vec(const vec3& a, const vec3& b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

// Every field but source_file.
void expect_same_settings(const settings& a, const settings& b) {
  EXPECT_EQ(a.num_channels, b.num_channels);
  EXPECT_EQ(a.frame_samples, b.frame_samples);
  EXPECT_EQ(a.sample_rate_hz, b.sample_rate_hz);
  ASSERT_EQ(a.mic_positions_m.size(), b.mic_positions_m.size());
  for (std::size_t i = 0; i < a.mic_positions_m.size(); ++i)
    EXPECT_TRUE(same_vec(a.mic_positions_m[i], b.mic_positions_m[i])) << "micro_" << i + 1;
  EXPECT_EQ(a.input_port_names, b.input_port_names);
  EXPECT_EQ(a.output_port_names, b.output_port_names);
  EXPECT_EQ(a.passthrough_filtered, b.passthrough_filtered);
  EXPECT_EQ(a.radii_m, b.radii_m);
  EXPECT_EQ(a.origin_is_centroid, b.origin_is_centroid);
  EXPECT_EQ(a.array_name, b.array_name);
  EXPECT_EQ(a.has_pose, b.has_pose);
  EXPECT_TRUE(same_vec(a.pose_position_m, b.pose_position_m));
  EXPECT_EQ(a.pose_yaw_deg, b.pose_yaw_deg);
  EXPECT_EQ(a.pose_pitch_deg, b.pose_pitch_deg);
  EXPECT_EQ(a.pose_roll_deg, b.pose_roll_deg);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_TRUE(same_vec(a.array_pose.rotation[i], b.array_pose.rotation[i]));
  EXPECT_TRUE(same_vec(a.array_pose.translation_m, b.array_pose.translation_m));
  EXPECT_EQ(a.hop_ms, b.hop_ms);
  EXPECT_EQ(a.hop_samples, b.hop_samples);
  EXPECT_EQ(a.recursion_depth, b.recursion_depth);
  EXPECT_EQ(a.speed_of_sound_m_s, b.speed_of_sound_m_s);
  EXPECT_EQ(a.band_low_hz, b.band_low_hz);
  EXPECT_EQ(a.band_high_hz, b.band_high_hz);
  EXPECT_EQ(a.noise_reduction, b.noise_reduction);
  EXPECT_EQ(a.domain, b.domain);
  EXPECT_EQ(a.weighting, b.weighting);
  EXPECT_EQ(a.phat_beta, b.phat_beta);
  EXPECT_EQ(a.interpolation, b.interpolation);
  EXPECT_EQ(a.activity_threshold_sigma, b.activity_threshold_sigma);
  EXPECT_EQ(a.activity_floor_window_s, b.activity_floor_window_s);
  EXPECT_EQ(a.activity_floor_ratio, b.activity_floor_ratio);
  EXPECT_EQ(a.average_frames, b.average_frames);
  EXPECT_EQ(a.average_points, b.average_points);
  EXPECT_EQ(a.sectors, b.sectors);
  EXPECT_EQ(a.sector_alpha, b.sector_alpha);
  EXPECT_EQ(a.sector_heights_m, b.sector_heights_m);
}

// ---------------------------------------------------------------------------------------------------------------
// Parser

TEST(config, parses_nested_blocks_keys_and_positions) {
  const auto root = config::parse_text("a{\n  b: 1\n  c{\n    d: word\n  }\n}\n", "x.conf");
  EXPECT_TRUE(root.is_block);
  ASSERT_EQ(root.children.size(), 1u);
  const auto& a = root.children[0];
  EXPECT_EQ(a.name, "a");
  EXPECT_TRUE(a.is_block);
  EXPECT_EQ(a.line, 1);
  EXPECT_EQ(a.column, 1);
  ASSERT_EQ(a.children.size(), 2u);
  EXPECT_EQ(a.children[0].name, "b");
  EXPECT_FALSE(a.children[0].is_block);
  EXPECT_EQ(a.children[0].value, "1");
  EXPECT_EQ(a.children[0].line, 2);
  EXPECT_EQ(a.children[0].column, 3);
  EXPECT_EQ(a.children[0].value_line, 2);
  EXPECT_EQ(a.children[0].value_column, 6);
  const auto* c = a.find("c");
  ASSERT_NE(c, nullptr);
  EXPECT_TRUE(c->is_block);
  ASSERT_NE(c->find("d"), nullptr);
  EXPECT_EQ(c->find("d")->value, "word");
  EXPECT_EQ(c->find("d")->line, 4);
  EXPECT_EQ(c->find("d")->column, 5);
  EXPECT_EQ(a.find("zzz"), nullptr);
}

TEST(config, colon_spacing_variants_all_parse) {
  const auto root = config::parse_text("k1:1\nk2 :2\nk3: 3\nk4 : 4\nk5\t:\t5\n", "x.conf");
  ASSERT_EQ(root.children.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(root.children[i].name, "k" + std::to_string(i + 1));
    EXPECT_EQ(root.children[i].value, std::to_string(i + 1));
    EXPECT_FALSE(root.children[i].is_block);
  }
  EXPECT_EQ(root.children[3].value_column, 6);  // "k4 : 4"
}

TEST(config, one_line_blocks_and_space_separated_entries) {
  const auto root = config::parse_text("micro_1{ posx: 0.08 posy: 0.06 posz: 0.02 } b{c{d:1}}e{}", "x.conf");
  ASSERT_EQ(root.children.size(), 3u);
  const auto& m = root.children[0];
  ASSERT_EQ(m.children.size(), 3u);
  EXPECT_EQ(m.children[0].value, "0.08");
  EXPECT_EQ(m.children[1].value, "0.06");
  EXPECT_EQ(m.children[2].name, "posz");
  EXPECT_EQ(m.children[2].value, "0.02");
  EXPECT_EQ(m.children[2].column, 32);
  ASSERT_EQ(root.children[1].children.size(), 1u);
  EXPECT_EQ(root.children[1].children[0].children[0].value, "1");
  EXPECT_TRUE(root.children[2].is_block);
  EXPECT_TRUE(root.children[2].children.empty());
}

TEST(config, comments_are_ignored_to_end_of_line) {
  const auto root = config::parse_text("# head\nrate:48000# Hz\n  # k: 1\nb{ # open\n x: 2 # m\n} # done", "x.conf");
  ASSERT_EQ(root.children.size(), 2u);
  EXPECT_EQ(root.children[0].value, "48000");
  ASSERT_EQ(root.children[1].children.size(), 1u);
  EXPECT_EQ(root.children[1].children[0].value, "2");
}

TEST(config, quoted_strings_keep_spaces_colons_and_hashes) {
  const auto root = config::parse_text("a: \"system:capture 1 # not a comment\" b: \"\" c: -1.5e-3 d: x/y,z+w", "x");
  ASSERT_EQ(root.children.size(), 4u);
  EXPECT_EQ(root.children[0].value, "system:capture 1 # not a comment");
  EXPECT_EQ(root.children[0].value_column, 4);
  EXPECT_EQ(root.children[1].value, "");
  EXPECT_EQ(root.children[2].value, "-1.5e-3");
  EXPECT_EQ(root.children[3].value, "x/y,z+w");
}

TEST(config, find_all_returns_every_child_with_the_name) {
  const auto root = config::parse_text("a: 1 b: 2 a: 3 a{ }", "x");
  const auto all = root.find_all("a");
  ASSERT_EQ(all.size(), 3u);
  EXPECT_EQ(all[1]->value, "3");
  EXPECT_TRUE(all[2]->is_block);
  EXPECT_EQ(root.find("a")->value, "1");
}

std::vector<diagnostic> syntax_problems(const std::string& text) {
  try {
    config::parse_text(text, "t.conf");
  } catch (const input_error& e) {
    return e.problems();
  }
  ADD_FAILURE() << "expected a syntax error for:\n" << text;
  return {};
}

TEST(config, unclosed_block_is_reported_where_it_opens) {
  const auto ps = syntax_problems("a{\n  b{\n    c: 1\n  }\n");
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].file, "t.conf");
  EXPECT_EQ(ps[0].line, 1);
  EXPECT_EQ(ps[0].column, 1);
  EXPECT_EQ(ps[0].key_path, "a");
  EXPECT_NE(ps[0].message.find("never closed"), std::string::npos);
}

TEST(config, stray_closing_brace) {
  const auto ps = syntax_problems("a{ b: 1 }\n  }\n");
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].line, 2);
  EXPECT_EQ(ps[0].column, 3);
  EXPECT_EQ(ps[0].value, "}");
  EXPECT_NE(ps[0].message.find("unmatched '}'"), std::string::npos);
}

TEST(config, missing_value_is_not_taken_from_the_next_line_or_entry) {
  const auto ps = syntax_problems("m{\n  posx:\n  posy: 1 posz: posw: 2\n}\n");
  ASSERT_EQ(ps.size(), 2u) << dump(ps);
  EXPECT_EQ(ps[0].line, 2);
  EXPECT_EQ(ps[0].column, 3);
  EXPECT_EQ(ps[0].key_path, "m.posx");
  EXPECT_NE(ps[0].message.find("missing value"), std::string::npos);
  EXPECT_EQ(ps[1].line, 3);
  EXPECT_EQ(ps[1].column, 11);
  EXPECT_EQ(ps[1].key_path, "m.posz");
}

TEST(config, missing_colon) {
  const auto ps = syntax_problems("jack{\n  sample_rate 48000\n}\n");
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].line, 2);
  EXPECT_EQ(ps[0].column, 3);
  EXPECT_EQ(ps[0].key_path, "jack.sample_rate");
  EXPECT_EQ(ps[0].value, "48000");
  EXPECT_NE(ps[0].message.find("missing ':'"), std::string::npos);
}

TEST(config, name_without_colon_or_brace_at_end_of_line) {
  const auto ps = syntax_problems("a{\n  lonely\n  b: 1\n}\n");
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].line, 2);
  EXPECT_EQ(ps[0].column, 3);
  EXPECT_EQ(ps[0].key_path, "a.lonely");
  EXPECT_NE(ps[0].message.find("expected ':'"), std::string::npos);
}

TEST(config, unterminated_string_and_bad_characters) {
  const auto ps = syntax_problems("a: \"open\nb = 2\n");
  ASSERT_GE(ps.size(), 2u) << dump(ps);
  EXPECT_EQ(ps[0].line, 1);
  EXPECT_EQ(ps[0].column, 4);
  EXPECT_NE(ps[0].message.find("unterminated string"), std::string::npos);
  bool saw_equals = false;
  for (const auto& p : ps)
    if (p.line == 2 && p.column == 3 && p.value == "=" && p.message.find("key: value") != std::string::npos)
      saw_equals = true;
  EXPECT_TRUE(saw_equals) << dump(ps);
}

TEST(config, all_syntax_errors_of_a_file_are_reported_in_order) {
  const auto ps = syntax_problems("}\na{\n  x:\n  y 1\n  {\n");
  // stray '}', missing value, missing ':', '{' without a name, unclosed a{.
  ASSERT_EQ(ps.size(), 5u) << dump(ps);
  EXPECT_EQ(ps[0].line, 1);
  EXPECT_EQ(ps[1].line, 2);  // a{ never closed: reported where it opens
  EXPECT_NE(ps[1].message.find("never closed"), std::string::npos);
  EXPECT_EQ(ps[2].line, 3);
  EXPECT_EQ(ps[3].line, 4);
  EXPECT_EQ(ps[4].line, 5);
  EXPECT_NE(ps[4].message.find("without a block name"), std::string::npos);
  // The exception's text holds every line.
  try {
    config::parse_text("}\na{\n  x:\n  y 1\n  {\n", "t.conf");
  } catch (const input_error& e) {
    EXPECT_NE(std::string(e.what()).find("t.conf:4:3: a.y = 1:"), std::string::npos) << e.what();
  }
}

TEST(config, absurd_nesting_is_refused_not_overflowed) {
  std::string deep;
  for (int i = 0; i < 100000; ++i) deep += "a{";
  const auto ps = syntax_problems(deep);
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0].column, 2 * 64 + 1);  // the 65th "a{"
  EXPECT_NE(ps[0].message.find("nested more than 64 deep"), std::string::npos) << dump(ps);
  std::string ok;
  for (int i = 0; i < 64; ++i) ok += "a{";
  ok += "k: 1";
  for (int i = 0; i < 64; ++i) ok += "}";
  EXPECT_NO_THROW(config::parse_text(ok, "t.conf"));
}

TEST(config, parse_file_of_a_missing_file_names_it) {
  const std::string path = "/nonexistent/earshot/none.conf";
  try {
    config::parse_file(path);
    FAIL() << "no error";
  } catch (const input_error& e) {
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_EQ(e.problems()[0].file, path);
    EXPECT_NE(e.problems()[0].message.find("cannot open"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
}

TEST(config, load_settings_of_a_directory_or_missing_file_is_an_input_error) {
  EXPECT_THROW(earshot::load_settings("/nonexistent/x.conf"), input_error);
  try {
    earshot::load_settings("/tmp");
    FAIL() << "no error";
  } catch (const input_error& e) {
    EXPECT_EQ(e.problems().at(0).file, "/tmp");
  }
}

TEST(config, edit_distance_counts_edits) {
  EXPECT_EQ(config::edit_distance("", ""), 0);
  EXPECT_EQ(config::edit_distance("abc", ""), 3);
  EXPECT_EQ(config::edit_distance("kitten", "sitting"), 3);
  EXPECT_EQ(config::edit_distance("posx", "posX"), 1);
  EXPECT_EQ(config::edit_distance("flaw", "lawn"), 2);
}

TEST(config, nearest_suggests_plausible_typos_only) {
  const std::vector<std::string> keys{"posx", "posy", "posz"};
  EXPECT_EQ(config::nearest("posX", keys).value_or(""), "posx");
  EXPECT_EQ(config::nearest("pos_y", keys).value_or(""), "posy");
  EXPECT_FALSE(config::nearest("colour", keys).has_value());
  EXPECT_FALSE(config::nearest("x", {"n", "l"}).has_value());
  EXPECT_EQ(config::nearest("sampel_rate", {"sample_rate", "capture_buffer_size"}).value_or(""), "sample_rate");
  EXPECT_FALSE(config::nearest("abc", {}).has_value());
}

// ---------------------------------------------------------------------------------------------------------------
// Shipped configs

TEST(config, roman_conf_has_the_papers_setup) {
  const settings s = earshot::load_settings(source_path("configs/roman.conf"));
  EXPECT_EQ(s.num_channels, 6);
  EXPECT_EQ(s.frame_samples, 4096);
  EXPECT_EQ(s.sample_rate_hz, 48000.0);
  const std::vector<vec3> mics{{0.080, 0.060, 0.020},   {0.080, -0.060, 0.000}, {-0.020, 0.090, -0.030},
                               {-0.030, -0.080, 0.040}, {-0.090, 0.010, 0.010}, {0.010, 0.000, 0.100}};
  ASSERT_EQ(s.mic_positions_m.size(), mics.size());
  for (std::size_t i = 0; i < mics.size(); ++i) EXPECT_TRUE(same_vec(s.mic_positions_m[i], mics[i])) << i;
  EXPECT_EQ(s.radii_m, (std::vector<double>{0.35, 0.65, 0.95, 2.0, 8.0}));
  EXPECT_EQ(s.hop_ms, 50.0);
  EXPECT_EQ(s.hop_samples, 2400);
  EXPECT_EQ(s.recursion_depth, 4);
  EXPECT_EQ(s.average_frames, 20);
  EXPECT_EQ(s.average_points, 20);
  EXPECT_EQ(s.sectors, 36);
  EXPECT_EQ(s.sector_heights_m, (std::vector<double>{0.0, 0.5, -0.5}));
  EXPECT_TRUE(s.origin_is_centroid);
  EXPECT_EQ(s.num_pairs(), 15);
  EXPECT_EQ(s.input_port_names, (std::vector<std::string>{"in_1", "in_2", "in_3", "in_4", "in_5", "in_6"}));
  EXPECT_EQ(s.output_port_names.back(), "out_6");
  EXPECT_EQ(s.source_file, source_path("configs/roman.conf"));
}

TEST(config, paper_only_conf_runs_on_defaults) {
  const settings p = earshot::load_settings(source_path("configs/paper_only.conf"));
  const settings r = earshot::load_settings(source_path("configs/roman.conf"));
  // roman.conf writes the defaults out, so the two must agree everywhere.
  expect_same_settings(p, r);
  const settings d;
  EXPECT_EQ(p.hop_samples, 2400);
  EXPECT_EQ(p.speed_of_sound_m_s, d.speed_of_sound_m_s);
  EXPECT_EQ(p.band_low_hz, 100.0);
  EXPECT_EQ(p.band_high_hz, 16000.0);
  EXPECT_TRUE(p.noise_reduction);
  EXPECT_EQ(p.domain, earshot::beam_domain::frequency);
  EXPECT_EQ(p.weighting, earshot::weighting_kind::phat);
  EXPECT_EQ(p.interpolation, 4);
  EXPECT_EQ(p.sector_alpha, 0.5);
  EXPECT_EQ(p.activity_threshold_sigma, 6.0);
  EXPECT_FALSE(p.passthrough_filtered);
  EXPECT_EQ(p.output_port_names, (std::vector<std::string>{"out_1", "out_2", "out_3", "out_4", "out_5", "out_6"}));
}

TEST(config, example_arrays_have_their_geometry) {
  struct expected_array {
    const char* file;
    int mics;
    double circumradius_m;
  };
  for (const auto& e : {expected_array{"configs/circle6.conf", 6, 0.1}, expected_array{"configs/tetra4.conf", 4, 0.1},
                        expected_array{"configs/cube8.conf", 8, 0.06 * std::sqrt(3.0)}}) {
    SCOPED_TRACE(e.file);
    const settings s = earshot::load_settings(source_path(e.file));
    EXPECT_EQ(s.num_channels, e.mics);
    EXPECT_EQ(s.radii_m, (std::vector<double>{0.35, 0.65, 0.95, 2.0, 8.0}));
    const auto frame = s.mics_array_frame();
    ASSERT_EQ(static_cast<int>(frame.size()), e.mics);
    for (const auto& p : frame) EXPECT_NEAR(earshot::norm(p), e.circumradius_m, 1e-9);
  }
  const auto circle = earshot::load_settings(source_path("configs/circle6.conf")).mic_positions_m;
  for (std::size_t i = 0; i + 1 < circle.size(); ++i)
    EXPECT_NEAR(earshot::norm(circle[i + 1] - circle[i]), 0.1, 1e-9);  // hexagon side = radius
  const auto tetra = earshot::load_settings(source_path("configs/tetra4.conf")).mic_positions_m;
  for (std::size_t i = 0; i < tetra.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      EXPECT_NEAR(earshot::norm(tetra[i] - tetra[j]), 0.1 * std::sqrt(8.0 / 3.0), 1e-9);
}

TEST(config, mics_array_frame_moves_origin_to_centroid_only_when_asked) {
  const settings c = load_text(base_text);
  const auto frame = c.mics_array_frame();
  ASSERT_EQ(frame.size(), 4u);
  vec3 sum;
  for (const auto& p : frame) sum = sum + p;
  EXPECT_NEAR(earshot::norm(sum), 0.0, 1e-15);
  EXPECT_NEAR(frame[0].x, 0.1, 1e-15);
  EXPECT_NEAR(frame[0].y, -0.025, 1e-15);
  EXPECT_NEAR(frame[3].z, 0.075, 1e-15);
  const settings w = load_text(base_text + "array{ origin: config }\n");
  EXPECT_FALSE(w.origin_is_centroid);
  const auto as_written = w.mics_array_frame();
  for (std::size_t i = 0; i < 4; ++i) EXPECT_TRUE(same_vec(as_written[i], w.mic_positions_m[i]));
}

// ---------------------------------------------------------------------------------------------------------------
// Values and derived settings

TEST(config, base_text_is_valid_and_defaults_fill_the_rest) {
  const settings s = load_text(base_text);
  EXPECT_EQ(s.num_channels, 4);
  EXPECT_EQ(s.radii_m, (std::vector<double>{0.5, 2.0}));
  EXPECT_EQ(s.sector_heights_m, (std::vector<double>{0.0, 0.5, -0.5}));
  EXPECT_EQ(s.input_port_names.size(), 4u);
  EXPECT_EQ(s.hop_samples, 2400);
}

TEST(config, every_extra_key_is_read) {
  const settings s = load_text(base_text +
                               "array{ origin: config }\n"
                               "frames{ hop_ms: 10.01 }\n"
                               "grid{ recursion_depth: 2 }\n"
                               "propagation{ speed_of_sound: 340.5 }\n"
                               "filter{ band_low_hz: 0 band_high_hz: 24000 noise_reduction: on }\n"
                               "beamformer{ domain: time weighting: phat_beta phat_beta: 0.6 interpolation: 8 }\n"
                               "activity{ threshold_sigma: 4.5 floor_window_s: 7 floor_ratio: 1 }\n"
                               "average{ n: 1000 l: 324 }\n"
                               "sector_map{ sectors: 72 alpha: 1 height_count: 2 height_1{ height: 0.25 }\n"
                               "            height_2{ height: -1 } }\n"
                               "jack_ports{ passthrough: filtered input_2: \"mic two\" output_4: speaker }\n");
  EXPECT_FALSE(s.origin_is_centroid);
  EXPECT_EQ(s.hop_ms, 10.01);
  EXPECT_EQ(s.hop_samples, 480);  // round(480.48)
  EXPECT_EQ(s.recursion_depth, 2);
  EXPECT_EQ(s.speed_of_sound_m_s, 340.5);
  EXPECT_EQ(s.band_low_hz, 0.0);
  EXPECT_EQ(s.band_high_hz, 24000.0);
  EXPECT_TRUE(s.noise_reduction);
  EXPECT_EQ(s.domain, earshot::beam_domain::time);
  EXPECT_EQ(s.weighting, earshot::weighting_kind::phat_beta);
  EXPECT_EQ(s.phat_beta, 0.6);
  EXPECT_EQ(s.interpolation, 8);
  EXPECT_EQ(s.activity_threshold_sigma, 4.5);
  EXPECT_EQ(s.activity_floor_window_s, 7.0);
  EXPECT_EQ(s.activity_floor_ratio, 1.0);
  EXPECT_EQ(s.average_frames, 1000);
  EXPECT_EQ(s.average_points, 324);  // all of 2 spheres x 162 points
  EXPECT_EQ(s.sectors, 72);
  EXPECT_EQ(s.sector_alpha, 1.0);
  EXPECT_EQ(s.sector_heights_m, (std::vector<double>{0.25, -1.0}));
  EXPECT_TRUE(s.passthrough_filtered);
  EXPECT_EQ(s.input_port_names, (std::vector<std::string>{"in_1", "mic two", "in_3", "in_4"}));
  EXPECT_EQ(s.output_port_names, (std::vector<std::string>{"out_1", "out_2", "out_3", "speaker"}));
}

TEST(config, integers_may_be_written_with_a_zero_fraction) {
  const settings s = load_text(edit("max_number_of_channel: 4", "max_number_of_channel: 4.0"));
  EXPECT_EQ(s.num_channels, 4);
}

TEST(config, defaults_adapt_to_low_sample_rates_and_short_frames) {
  // 8 kHz: band_high_hz defaults to Nyquist, not 16000; 1024-sample frames: the 50 ms hop shrinks to a frame.
  const settings s = load_text(edit("sample_rate: 48000", "sample_rate: 8000"));
  EXPECT_EQ(s.band_high_hz, 4000.0);
  EXPECT_EQ(s.hop_samples, 400);
  const settings f = load_text(edit("capture_buffer_size: 4096", "capture_buffer_size: 1024"));
  EXPECT_EQ(f.hop_samples, 1024);
  EXPECT_NEAR(f.hop_ms, 1024 / 48.0, 1e-12);
  // l defaults to at most the grid: depth 0 with two radii has 24 points, so l = 20 still fits; one radius: 12.
  const settings g = load_text(edit("refinement_distance_count: 2\n", "refinement_distance_count: 1\n",
                                    edit("  refinement_distance_2{ refinement_distance: 2 }\n", "")) +
                               "grid{ recursion_depth: 0 }");
  EXPECT_EQ(g.average_points, 12);
}

// ---------------------------------------------------------------------------------------------------------------
// Validation: one problem at a time, with its place, key path, value and message

TEST(config, non_integer_channel_count) {
  const auto ps = problems_of(edit("max_number_of_channel: 4", "max_number_of_channel: 6.5"));
  expect_problem(ps, 2, 26, "jack.max_number_of_channel", "6.5", "not an integer");
  EXPECT_NE(problem_at(ps, "jack.max_number_of_channel").message.find("[2, 64]"), std::string::npos);
}

TEST(config, channel_count_out_of_range) {
  expect_problem(problems_of(edit("max_number_of_channel: 4", "max_number_of_channel: 1")), 2, 26,
                 "jack.max_number_of_channel", "1", "out of range");
  expect_problem(problems_of(edit("max_number_of_channel: 4", "max_number_of_channel: 65")), 2, 26,
                 "jack.max_number_of_channel", "65", "[2, 64]");
}

TEST(config, sample_rate_must_be_a_number_in_range) {
  expect_problem(problems_of(edit("sample_rate: 48000", "sample_rate: 500")), 4, 16, "jack.sample_rate", "500",
                 "[1000, 384000]");
  expect_problem(problems_of(edit("sample_rate: 48000", "sample_rate: fast")), 4, 16, "jack.sample_rate", "fast",
                 "not a number");
  expect_problem(problems_of(edit("sample_rate: 48000", "sample_rate: 48k")), 4, 16, "jack.sample_rate", "48k",
                 "not a number");
  expect_problem(problems_of(edit("sample_rate: 48000", "sample_rate: nan")), 4, 16, "jack.sample_rate", "nan",
                 "not a number");
}

TEST(config, capture_buffer_size_must_be_a_power_of_two) {
  expect_problem(problems_of(edit("capture_buffer_size: 4096", "capture_buffer_size: 4000")), 3, 24,
                 "jack.capture_buffer_size", "4000", "power of two");
  expect_problem(problems_of(edit("capture_buffer_size: 4096", "capture_buffer_size: 32")), 3, 24,
                 "jack.capture_buffer_size", "32", "[64, 65536]");
  expect_problem(problems_of(edit("capture_buffer_size: 4096", "capture_buffer_size: 131072")), 3, 24,
                 "jack.capture_buffer_size", "131072", "out of range");
}

TEST(config, non_numeric_coordinate) {
  const auto ps = problems_of(edit("micro_4{ posx: 0 posy: 0 posz", "micro_4{ posx: 0 posy: abc posz"));
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  expect_problem(ps, 8, 26, "jack.micro_4.posy", "abc", "not a number");
  EXPECT_EQ(ps[0].to_string(), "t.conf:8:26: jack.micro_4.posy = abc: " + ps[0].message);
}

TEST(config, missing_microphone) {
  const auto ps = problems_of(edit("  micro_3{ posx: 0 posy: 0.1 posz: 0 }\n", "\n"));
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  expect_problem(ps, 1, 1, "jack.micro_3", "", "missing block 'micro_3");
  EXPECT_NE(ps[0].message.find("max_number_of_channel is 4"), std::string::npos) << ps[0].message;
}

TEST(config, duplicated_microphone_block) {
  const auto ps = problems_of(edit("micro_3{ posx: 0 posy: 0.1", "micro_2{ posx: 0 posy: 0.1"));
  expect_problem(ps, 7, 3, "jack.micro_2", "", "duplicate block 'micro_2'");
  EXPECT_NE(problem_at(ps, "jack.micro_2").message.find("first given at line 6, column 3"), std::string::npos);
  expect_problem(ps, 1, 1, "jack.micro_3", "", "missing block");  // and micro_3 is now missing
}

TEST(config, duplicated_key) {
  const auto ps = problems_of(edit("micro_1{ posx: 0.1 posy", "micro_1{ posx: 0.1 posx: 0.2 posy"));
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  expect_problem(ps, 5, 22, "jack.micro_1.posx", "0.2", "duplicate key 'posx' in jack.micro_1");
}

TEST(config, duplicated_top_level_block) {
  const auto ps = problems_of(base_text + "grid{ recursion_depth: 3 }\ngrid{ recursion_depth: 2 }\n");
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  expect_problem(ps, 16, 1, "grid", "", "duplicate block 'grid' at the top level (first given at line 15");
}

TEST(config, microphone_beyond_the_count) {
  const auto ps =
      problems_of(edit("}\nrefinement_count{", "  micro_7{ posx: 0.2 posy: 0.2 posz: 0.2 }\n}\nrefinement_count{"));
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  expect_problem(ps, 9, 3, "jack.micro_7", "", "beyond max_number_of_channel (4)");
}

TEST(config, microphone_missing_a_coordinate) {
  const auto ps = problems_of(edit("micro_2{ posx: -0.1 posy: 0 posz: 0 }", "micro_2{ posx: -0.1 posy: 0 }"));
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  expect_problem(ps, 6, 3, "jack.micro_2.posz", "", "missing required key 'posz' in jack.micro_2");
}

TEST(config, microphone_numbering_starts_at_one) {
  const auto ps = problems_of(edit("micro_1{", "micro_0{"));
  expect_problem(ps, 5, 3, "jack.micro_0", "", "numbering starts at 1");
  expect_problem(ps, 1, 1, "jack.micro_1", "", "missing block");
}

TEST(config, coincident_microphones) {
  const auto ps = problems_of(edit("micro_2{ posx: -0.1 posy", "micro_2{ posx: 0.1005 posy"));
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  expect_problem(ps, 6, 3, "jack.micro_2", "", "from micro_1");
  EXPECT_NE(ps[0].message.find("at least 1 mm apart"), std::string::npos);
  // 1.5 mm apart is fine.
  EXPECT_NO_THROW(load_text(edit("micro_2{ posx: -0.1 posy", "micro_2{ posx: 0.1015 posy")));
}

TEST(config, radius_count_must_match_blocks) {
  const auto more = problems_of(edit("refinement_distance_count: 2", "refinement_distance_count: 3"));
  ASSERT_EQ(more.size(), 1u) << dump(more);
  expect_problem(more, 10, 1, "refinement_count.refinement_distance_3", "", "missing block 'refinement_distance_3");
  const auto fewer = problems_of(edit("refinement_distance_count: 2", "refinement_distance_count: 1"));
  ASSERT_EQ(fewer.size(), 1u) << dump(fewer);
  expect_problem(fewer, 13, 3, "refinement_count.refinement_distance_2", "", "beyond refinement_distance_count (1)");
}

TEST(config, radius_block_needs_its_key_and_a_valid_radius) {
  const auto ps = problems_of(edit("refinement_distance_2{ refinement_distance: 2 }", "refinement_distance_2{ }"));
  expect_problem(ps, 13, 3, "refinement_count.refinement_distance_2.refinement_distance", "",
                 "missing required key 'refinement_distance'");
  expect_problem(problems_of(edit("refinement_distance: 2 ", "refinement_distance: 200 ")), 13, 47,
                 "refinement_count.refinement_distance_2.refinement_distance", "200", "<= 100");
  expect_problem(problems_of(edit("refinement_distance: 2 ", "refinement_distance: -2 ")), 13, 47,
                 "refinement_count.refinement_distance_2.refinement_distance", "-2", "> 0");
}

TEST(config, duplicate_radii) {
  const auto ps = problems_of(edit("refinement_distance: 2 ", "refinement_distance: 0.5 "));
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  expect_problem(ps, 13, 47, "refinement_count.refinement_distance_2.refinement_distance", "0.5", "duplicate radius");
  EXPECT_NE(ps[0].message.find("refinement_distance_1"), std::string::npos);
}

TEST(config, radius_inside_the_array) {
  // The farthest microphone is about 0.106 m from the centroid.
  const auto ps = problems_of(edit("refinement_distance: 0.5 ", "refinement_distance: 0.1 "));
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  expect_problem(ps, 12, 47, "refinement_count.refinement_distance_1.refinement_distance", "0.1", "inside the array");
  EXPECT_NE(ps[0].message.find("centroid"), std::string::npos);
  EXPECT_NO_THROW(load_text(edit("refinement_distance: 0.5 ", "refinement_distance: 0.11 ")));
  // With origin: config the distances are from (0, 0, 0): exactly 0.1, so 0.1 is still inside.
  const auto cfg =
      problems_of(edit("refinement_distance: 0.5 ", "refinement_distance: 0.1 ") + "array{ origin: config }\n");
  EXPECT_NE(problem_at(cfg, "refinement_count.refinement_distance_1.refinement_distance").message.find("config"),
            std::string::npos);
}

TEST(config, unknown_key_suggests_the_nearest) {
  const auto ps = problems_of(edit("micro_1{ posx:", "micro_1{ posX:"));
  const diagnostic d = problem_at(ps, "jack.micro_1.posX");
  EXPECT_EQ(d.line, 5);
  EXPECT_EQ(d.column, 12);
  EXPECT_EQ(d.value, "0.1");
  EXPECT_EQ(d.message, "unknown key 'posX' in jack.micro_1; did you mean 'posx'?");
  EXPECT_EQ(ps.size(), 1u) << dump(ps);  // the suggestion stands for "posx is missing"
  // Without a close match, the missing key is reported too.
  const auto far = problems_of(edit("micro_1{ posx:", "micro_1{ colour:"));
  ASSERT_EQ(far.size(), 2u) << dump(far);
  expect_problem(far, 5, 3, "jack.micro_1.posx", "", "missing required key 'posx' in jack.micro_1");
  EXPECT_NE(problem_at(far, "jack.micro_1.colour").message.find("known here: posx, posy, posz"), std::string::npos);
}

TEST(config, unknown_names_at_every_level) {
  const auto top = problems_of(base_text + "grd{ recursion_depth: 3 }\n");
  ASSERT_EQ(top.size(), 1u) << dump(top);
  EXPECT_EQ(top[0].message, "unknown block 'grd' at the top level; did you mean 'grid'?");
  EXPECT_EQ(top[0].line, 15);
  const auto jack = problems_of(edit("sample_rate: 48000", "sampel_rate: 48000"));
  expect_problem(jack, 4, 3, "jack.sampel_rate", "48000", "did you mean 'sample_rate'?");
  const auto mic = problems_of(edit("micro_3{", "mikro_3{"));
  expect_problem(mic, 7, 3, "jack.mikro_3", "", "did you mean 'micro_3'?");
  EXPECT_EQ(mic.size(), 1u) << dump(mic);
  const auto far = problems_of(base_text + "xylophone{ keys: 100 }\n");
  ASSERT_EQ(far.size(), 1u);
  EXPECT_NE(far[0].message.find("known here: jack, refinement_count"), std::string::npos) << far[0].message;
  const auto inner = problems_of(base_text + "average{ m: 3 }\n");
  expect_problem(inner, 15, 10, "average.m", "3", "unknown key 'm' in average");
}

TEST(config, scalar_where_a_block_belongs_and_the_reverse) {
  const auto ps = problems_of(edit("  micro_1{ posx: 0.1 posy: 0 posz: 0 }", "  micro_1: 5"));
  ASSERT_EQ(ps.size(), 1u) << dump(ps);  // and no "missing micro_1" on top of it
  expect_problem(ps, 5, 3, "jack.micro_1", "5", "must be a block");
  const auto rev = problems_of(edit("sample_rate: 48000", "sample_rate{ hz: 48000 }"));
  ASSERT_EQ(rev.size(), 1u) << dump(rev);
  expect_problem(rev, 4, 3, "jack.sample_rate", "", "is a key");
  const auto top = problems_of(base_text + "grid: 4\n");
  expect_problem(top, 15, 1, "grid", "4", "must be a block");
}

TEST(config, required_blocks_and_keys) {
  const auto empty = problems_of("");
  ASSERT_EQ(empty.size(), 2u) << dump(empty);
  EXPECT_EQ(problem_at(empty, "jack").line, 0);
  EXPECT_NE(problem_at(empty, "refinement_count").message.find("missing required block"), std::string::npos);
  const auto no_count = problems_of(edit("  max_number_of_channel: 4\n", "\n"));
  ASSERT_EQ(no_count.size(), 1u) << dump(no_count);
  expect_problem(no_count, 1, 1, "jack.max_number_of_channel", "", "missing required key");
  const auto no_radii = problems_of(edit("  refinement_distance_count: 2\n", "\n"));
  expect_problem(no_radii, 10, 1, "refinement_count.refinement_distance_count", "", "missing required key");
}

struct range_case {
  std::string block;  // appended as line 15
  std::string key_path;
  std::string value;
  std::string message_part;
};

TEST(config, ranges_of_the_extra_blocks) {
  const std::vector<range_case> cases{
      {"grid{ recursion_depth: 7 }", "grid.recursion_depth", "7", "[0, 6]"},
      {"grid{ recursion_depth: 2.5 }", "grid.recursion_depth", "2.5", "not an integer"},
      {"propagation{ speed_of_sound: 100 }", "propagation.speed_of_sound", "100", "[200, 500]"},
      {"filter{ band_low_hz: -1 }", "filter.band_low_hz", "-1", ">= 0"},
      {"filter{ band_low_hz: 17000 }", "filter.band_low_hz", "17000", "must be below band_high_hz (16000 Hz)"},
      {"filter{ band_low_hz: 600 band_high_hz: 500 }", "filter.band_low_hz", "600", "must be below"},
      {"filter{ band_high_hz: 30000 }", "filter.band_high_hz", "30000", "at most 24000 Hz"},
      {"filter{ noise_reduction: yes }", "filter.noise_reduction", "yes", "expected one of: on, off"},
      {"beamformer{ phat_beta: 1.5 }", "beamformer.phat_beta", "1.5", "[0, 1]"},
      {"beamformer{ interpolation: 0 }", "beamformer.interpolation", "0", "[1, 16]"},
      {"beamformer{ interpolation: 17 }", "beamformer.interpolation", "17", "out of range"},
      {"beamformer{ weighting: phat_bta }", "beamformer.weighting", "phat_bta", "did you mean 'phat_beta'?"},
      {"beamformer{ domain: space }", "beamformer.domain", "space", "frequency, time"},
      {"activity{ threshold_sigma: 0 }", "activity.threshold_sigma", "0", "> 0"},
      {"activity{ floor_window_s: -1 }", "activity.floor_window_s", "-1", "> 0"},
      {"activity{ floor_ratio: 0.5 }", "activity.floor_ratio", "0.5", ">= 1"},
      {"average{ n: 0 }", "average.n", "0", "[1, 1000]"},
      {"average{ n: 1001 }", "average.n", "1001", "[1, 1000]"},
      {"average{ l: 0 }", "average.l", "0", ">= 1"},
      {"average{ l: 5125 }", "average.l", "5125", "more than the 5124 points of the grid"},
      {"sector_map{ sectors: 3 }", "sector_map.sectors", "3", "[4, 360]"},
      {"sector_map{ sectors: 361 }", "sector_map.sectors", "361", "[4, 360]"},
      {"sector_map{ alpha: 0 }", "sector_map.alpha", "0", "(0, 1]"},
      {"sector_map{ alpha: 1.01 }", "sector_map.alpha", "1.01", "(0, 1]"},
      {"frames{ hop_ms: 0 }", "frames.hop_ms", "0", "> 0"},
      {"frames{ hop_ms: 0.01 }", "frames.hop_ms", "0.01", "shorter than one sample"},
      {"frames{ hop_ms: 100 }", "frames.hop_ms", "100", "longer than capture_buffer_size (4096 samples)"},
      {"array{ origin: middle }", "array.origin", "middle", "centroid, config"},
      {"jack_ports{ passthrough: cooked }", "jack_ports.passthrough", "cooked", "raw, filtered"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.block);
    const auto ps = problems_of(base_text + c.block + "\n");
    ASSERT_EQ(ps.size(), 1u) << dump(ps);
    const int column = static_cast<int>(c.block.rfind(" " + c.value)) + 2;
    expect_problem(ps, 15, column, c.key_path, c.value, c.message_part);
  }
  // The edges of the ranges are accepted.
  EXPECT_NO_THROW(load_text(base_text + "average{ n: 1 l: 5124 }\nframes{ hop_ms: 85.3 }\n"
                                        "sector_map{ sectors: 4 alpha: 1 }\nbeamformer{ phat_beta: 0 }\n"
                                        "filter{ band_high_hz: 24000 }\ngrid{ recursion_depth: 4 }\n"));
}

TEST(config, array_pose_is_read_with_defaults_and_ranges) {
  const settings none = load_text(base_text);
  EXPECT_FALSE(none.has_pose);
  EXPECT_TRUE(same_vec(none.array_pose.to_world({1, 2, 3}), {1, 2, 3}));

  const settings s = load_text(base_text + "array{ name: left_head pose{ posx: 1.0 posy: 2.0 posz: 1.2 yaw: 30 } }\n");
  EXPECT_TRUE(s.has_pose);
  EXPECT_EQ(s.array_name, "left_head");
  EXPECT_TRUE(same_vec(s.pose_position_m, {1.0, 2.0, 1.2}));
  EXPECT_EQ(s.pose_yaw_deg, 30.0);
  EXPECT_EQ(s.pose_pitch_deg, 0.0);  // absent keys take 0
  EXPECT_EQ(s.pose_roll_deg, 0.0);
  const vec3 w = s.array_pose.to_world({1, 0, 0});
  EXPECT_NEAR(w.x, 1.0 + std::sqrt(3.0) / 2.0, 1e-12);
  EXPECT_NEAR(w.y, 2.5, 1e-12);
  EXPECT_NEAR(w.z, 1.2, 1e-12);

  // A given block is a pose, even an empty one: the output then carries world positions (the identity here).
  const settings empty = load_text(base_text + "array{ pose{ } }\n");
  EXPECT_TRUE(empty.has_pose);
  EXPECT_TRUE(same_vec(empty.array_pose.to_world({1, 2, 3}), {1, 2, 3}));

  // The edges of the ranges are accepted.
  EXPECT_NO_THROW(
      load_text(base_text + "array{ pose{ posx: -1000 posy: 1000 posz: 0 yaw: -360 pitch: 360 roll: 0 } }\n"));

  struct bad {
    std::string block, key_path, value, message_part;
  };
  for (const auto& c : std::vector<bad>{
           {"array{ pose{ posx: 1000.5 } }", "array.pose.posx", "1000.5", "out of range; expected m, in [-1000, 1000]"},
           {"array{ pose{ posy: -2000 } }", "array.pose.posy", "-2000", "[-1000, 1000]"},
           {"array{ pose{ posz: up } }", "array.pose.posz", "up", "not a number"},
           {"array{ pose{ yaw: 361 } }", "array.pose.yaw", "361", "out of range; expected degrees, in [-360, 360]"},
           {"array{ pose{ pitch: -400 } }", "array.pose.pitch", "-400", "[-360, 360]"},
           {"array{ pose{ roll: 1e3 } }", "array.pose.roll", "1e3", "[-360, 360]"},
       }) {
    SCOPED_TRACE(c.block);
    const auto ps = problems_of(base_text + c.block + "\n");
    ASSERT_EQ(ps.size(), 1u) << dump(ps);
    const int column = static_cast<int>(c.block.rfind(" " + c.value)) + 2;
    expect_problem(ps, 15, column, c.key_path, c.value, c.message_part);
  }
  // Names are checked as everywhere: a misspelt key gets a suggestion, a key where the block belongs is an error.
  const auto misspelt = problems_of(base_text + "array{ pose{ yaww: 3 } }\n");
  ASSERT_EQ(misspelt.size(), 1u) << dump(misspelt);
  EXPECT_NE(problem_at(misspelt, "array.pose.yaww").message.find("did you mean 'yaw'?"), std::string::npos)
      << dump(misspelt);
  const auto as_key = problems_of(base_text + "array{ pose: 3 }\n");
  ASSERT_EQ(as_key.size(), 1u) << dump(as_key);
  EXPECT_EQ(as_key[0].key_path, "array.pose") << dump(as_key);
}

TEST(config, sector_heights_follow_the_count_idiom) {
  const auto missing = problems_of(base_text + "sector_map{ height_count: 2 height_1{ height: 1 } }\n");
  ASSERT_EQ(missing.size(), 1u) << dump(missing);
  expect_problem(missing, 15, 1, "sector_map.height_2", "", "missing block 'height_2");
  const auto extra = problems_of(base_text + "sector_map{ height_1{ height: 1 } }\n");
  expect_problem(extra, 15, 1, "sector_map.height_count", "", "missing required key 'height_count'");
  const auto dup =
      problems_of(base_text + "sector_map{ height_count: 2 height_1{ height: 1 } height_2{ height: 1 } }\n");
  ASSERT_EQ(dup.size(), 1u) << dump(dup);
  expect_problem(dup, 15, 69, "sector_map.height_2.height", "1", "duplicate height");
  const auto beyond =
      problems_of(base_text + "sector_map{ height_count: 1 height_1{ height: 1 } height_2{ height: 2 } }\n");
  expect_problem(beyond, 15, 51, "sector_map.height_2", "", "beyond height_count (1)");
}

TEST(config, jack_port_names) {
  const auto beyond = problems_of(base_text + "jack_ports{ input_5: x }\n");
  ASSERT_EQ(beyond.size(), 1u) << dump(beyond);
  expect_problem(beyond, 15, 13, "jack_ports.input_5", "x", "beyond max_number_of_channel (4)");
  const auto clash = problems_of(base_text + "jack_ports{ input_1: a input_3: a }\n");
  ASSERT_EQ(clash.size(), 1u) << dump(clash);
  expect_problem(clash, 15, 33, "jack_ports.input_3", "a", "used by both input_1 and input_3");
  const auto clash_default = problems_of(base_text + "jack_ports{ output_2: in_1 }\n");
  expect_problem(clash_default, 15, 23, "jack_ports.output_2", "in_1", "must be unique");
  const auto empty = problems_of(base_text + "jack_ports{ output_2: \"\" }\n");
  expect_problem(empty, 15, 23, "jack_ports.output_2", "", "empty port name");
}

TEST(config, several_problems_in_one_file_are_all_reported_in_file_order) {
  std::string text = edit("sample_rate: 48000", "sample_rate: 4");
  text = edit("posy: 0.1", "posy: x", text);
  text = edit("refinement_distance_count: 2", "refinement_distance_count: two", text);
  text += "average{ n: 0 }\nbeamformer{ wieghting: phat }\n";
  const auto ps = problems_of(text);
  ASSERT_EQ(ps.size(), 5u) << dump(ps);
  EXPECT_EQ(ps[0].key_path, "jack.sample_rate");
  EXPECT_EQ(ps[1].key_path, "jack.micro_3.posy");
  EXPECT_EQ(ps[2].key_path, "refinement_count.refinement_distance_count");
  EXPECT_EQ(ps[3].key_path, "average.n");
  EXPECT_EQ(ps[4].key_path, "beamformer.wieghting");
  EXPECT_NE(ps[4].message.find("did you mean 'weighting'?"), std::string::npos);
  for (std::size_t i = 1; i < ps.size(); ++i) EXPECT_LT(ps[i - 1].line, ps[i].line);
}

TEST(config, syntax_errors_come_with_the_file_name_through_load_settings) {
  const std::string path = ::testing::TempDir() + "earshot_bad_syntax.conf";
  {
    std::ofstream out(path);
    out << "jack{\n  sample_rate 48000\n";
  }
  try {
    earshot::load_settings(path);
    FAIL() << "no error";
  } catch (const input_error& e) {
    ASSERT_EQ(e.problems().size(), 2u) << e.what();
    EXPECT_EQ(e.problems()[0].file, path);
    EXPECT_EQ(e.problems()[0].line, 1);  // jack{ never closed
    EXPECT_EQ(e.problems()[1].line, 2);  // missing ':'
  }
  std::remove(path.c_str());
}

// ---------------------------------------------------------------------------------------------------------------
// to_config_text

TEST(config, to_config_text_round_trips_roman) {
  const settings r = earshot::load_settings(source_path("configs/roman.conf"));
  const std::string text = earshot::to_config_text(r);
  const settings back = load_text(text);
  expect_same_settings(r, back);
  settings again = back;
  again.source_file = r.source_file;
  EXPECT_EQ(earshot::to_config_text(again), text) << "a second pass writes different text";
  // Readable: every key written, with units.
  for (const char* part : {"max_number_of_channel: 6",
                           "sample_rate: 48000  # Hz",
                           "micro_6{ posx: 0.01 posy: 0",
                           "refinement_distance_5{ refinement_distance: 8 }  # m",
                           "hop_ms: 50  # ms",
                           "(2400 samples)",
                           "recursion_depth: 4",
                           "2562 points per sphere",
                           "speed_of_sound: 343",
                           "noise_reduction: on",
                           "weighting: phat ",
                           "phat_beta: 0.8",
                           "n: 20",
                           "l: 20",
                           "height_3{ height: -0.5 }",
                           "input_6: \"in_6\"",
                           "output_1: \"out_1\"",
                           "passthrough: raw",
                           "floor_ratio: 1.5",
                           "origin: centroid"})
    EXPECT_NE(text.find(part), std::string::npos) << "missing '" << part << "' in:\n" << text;
  // No pose: written as a comment, so the text reads back without one.
  EXPECT_NE(text.find("  # pose{ posx: 0 posy: 0 posz: 0 yaw: 0 pitch: 0 roll: 0 }"), std::string::npos) << text;
  EXPECT_FALSE(back.has_pose);
}

TEST(config, to_config_text_round_trips_non_default_values) {
  settings s = load_text(base_text + "array{ origin: config }\n");
  s.mic_positions_m[0] = {0.1 + 1e-17, 1.0 / 3.0, -2e-7};  // needs every digit to come back exactly
  s.frame_samples = 8192;
  s.sample_rate_hz = 44100;
  s.radii_m = {0.7, 1.0 / 7.0 + 0.5};
  s.hop_ms = 23.3;
  s.hop_samples = 1028;  // round(23.3 * 44.1) = round(1027.53)
  s.recursion_depth = 3;
  s.speed_of_sound_m_s = 331.3;
  s.band_low_hz = 300;
  s.band_high_hz = 3400;
  s.noise_reduction = true;
  s.domain = earshot::beam_domain::time;
  s.weighting = earshot::weighting_kind::none;
  s.phat_beta = 0.25;
  s.interpolation = 1;
  s.activity_threshold_sigma = 3.25;
  s.activity_floor_window_s = 0.5;
  s.activity_floor_ratio = 2;
  s.average_frames = 7;
  s.average_points = 3;
  s.sectors = 8;
  s.sector_alpha = 0.125;
  s.sector_heights_m = {-0.3};
  s.passthrough_filtered = true;
  s.input_port_names = {"a b", "system:capture_2", "c", "d"};
  s.output_port_names = {"o1", "o2", "o3", "o#4"};
  s.has_pose = true;
  s.pose_position_m = {1.0 / 3.0, -2.5, 1.2};
  s.pose_yaw_deg = 30.125;
  s.pose_pitch_deg = -1e-3;
  s.pose_roll_deg = 359;
  s.array_pose = earshot::pose::from_euler_deg(s.pose_position_m, 30.125, -1e-3, 359);
  const std::string text = earshot::to_config_text(s);
  EXPECT_NE(text.find("  pose{ posx: 0.3333333333333333 posy: -2.5 posz: 1.2 yaw: 30.125 pitch: -0.001 roll: 359 }"),
            std::string::npos)
      << text;
  const settings back = load_text(text);
  expect_same_settings(s, back);
  EXPECT_EQ(back.weighting, earshot::weighting_kind::none);  // expect_same_settings compares it; be explicit too
  EXPECT_EQ(back.mic_positions_m[0].y, 1.0 / 3.0);
}

// ---------------------------------------------------------------------------------------------------------------
// One schema checker (config/schema.hpp), one diagnostics collector (core/diagnostics.hpp): a config and a scene
// with the same mistake get the same wording, and a file with very many problems gives a capped list.

// One source at one position, valid; the tests append entries inside scene{ (line 2) or replace a substring.
const std::string scene_text =
    "scene{\n"
    "  duration: 2\n"
    "  source_1{ signal: white position_1{ x: 1 y: 0 z: 0 } }\n"
    "}\n";

std::vector<diagnostic> scene_problems(const std::string& text) {
  try {
    (void)earshot::sim::scene_from_tree(config::parse_text(text, "t.scene"), "t.scene");
  } catch (const input_error& e) {
    return e.problems();
  }
  ADD_FAILURE() << "expected an input_error for:\n" << text;
  return {};
}

// The one problem of a file, as a line.
std::string only(const std::vector<diagnostic>& ps) {
  EXPECT_EQ(ps.size(), 1u) << dump(ps);
  return ps.empty() ? std::string() : ps.front().to_string();
}

TEST(schema, both_the_valid_texts_are_valid) {
  EXPECT_NO_THROW(load_text(base_text));
  EXPECT_NO_THROW((void)earshot::sim::scene_from_tree(config::parse_text(scene_text, "t.scene"), "t.scene"));
}

TEST(schema, duplicate_key_has_one_wording) {
  EXPECT_EQ(only(problems_of(edit("posx: 0.1 posy", "posx: 0.1 posx: 0.2 posy"))),
            "t.conf:5:22: jack.micro_1.posx = 0.2: duplicate key 'posx' in jack.micro_1 (first given at line 5, "
            "column 12)");
  EXPECT_EQ(only(scene_problems(edit("x: 1 y", "x: 1 x: 2 y", scene_text))),
            "t.scene:3:44: scene.source_1.position_1.x = 2: duplicate key 'x' in scene.source_1.position_1 (first "
            "given at line 3, column 39)");
  // Blocks likewise.
  EXPECT_EQ(only(problems_of(base_text + "grid{ }\ngrid{ }\n")),
            "t.conf:16:1: grid: duplicate block 'grid' at the top level (first given at line 15, column 1)");
  EXPECT_EQ(only(scene_problems(scene_text + "scene{ }\n")),
            "t.scene:5:1: scene: duplicate block 'scene' at the top level (first given at line 1, column 1)");
}

TEST(schema, unknown_key_has_one_wording_with_the_nearest_name) {
  EXPECT_EQ(only(problems_of(base_text + "grid{ recursion_dept: 3 }\n")),
            "t.conf:15:7: grid.recursion_dept = 3: unknown key 'recursion_dept' in grid; did you mean "
            "'recursion_depth'?");
  EXPECT_EQ(only(scene_problems(edit("duration: 2", "duraton: 2", scene_text))),
            "t.scene:2:3: scene.duraton = 2: unknown key 'duraton' in scene; did you mean 'duration'?");
  // Without a near name, the names known there are listed.
  EXPECT_EQ(only(problems_of(base_text + "grid{ colour: 3 }\n")),
            "t.conf:15:7: grid.colour = 3: unknown key 'colour' in grid; known here: recursion_depth");
  EXPECT_EQ(only(scene_problems(edit("duration: 2", "duration: 2 colour: 3", scene_text))),
            "t.scene:2:15: scene.colour = 3: unknown key 'colour' in scene; known here: duration, seed, snr_db, "
            "room, diffuse, source_N, array_N");
  // A misspelt numbered name is offered with its own number.
  EXPECT_EQ(only(scene_problems(edit("position_1{", "positon_1{", scene_text))),
            "t.scene:3:27: scene.source_1.positon_1: unknown block 'positon_1' in scene.source_1; did you mean "
            "'position_1'?");
}

TEST(schema, leading_zeros_in_numbered_names_are_refused_alike) {
  // One rule for configs and scenes: micro_01 is not micro_1; the message names the spelling to write, and the
  // entry it stands for is not reported missing on top of it.
  EXPECT_EQ(only(problems_of(edit("micro_2{", "micro_02{"))),
            "t.conf:6:3: jack.micro_02: 'micro_02': numbered names have no leading zeros; write 'micro_2'");
  EXPECT_EQ(only(scene_problems(edit("source_1{", "source_01{", scene_text))),
            "t.scene:3:3: scene.source_01: 'source_01': numbered names have no leading zeros; write 'source_1'");
  EXPECT_EQ(only(scene_problems(edit("position_1{", "position_01{", scene_text))),
            "t.scene:3:27: scene.source_1.position_01: 'position_01': numbered names have no leading zeros; write "
            "'position_1'");
  // And both count from 1.
  const auto zero = problems_of(edit("micro_1{", "micro_0{"));
  ASSERT_EQ(zero.size(), 2u) << dump(zero);  // and micro_1 is missing
  EXPECT_EQ(zero[1].to_string(), "t.conf:5:3: jack.micro_0: 'micro_0': numbering starts at 1");
  EXPECT_EQ(only(scene_problems(edit("source_1{", "source_0{", scene_text))),
            "t.scene:3:3: scene.source_0: 'source_0': numbering starts at 1");
  EXPECT_EQ(config::numbered_index("micro_12", "micro_"), 12);
  EXPECT_FALSE(config::numbered_index("micro_012", "micro_"));
  EXPECT_FALSE(config::numbered_index("micro_0", "micro_"));
  EXPECT_FALSE(config::numbered_index("micro_", "micro_"));
}

TEST(schema, out_of_range_and_wrong_types_have_one_wording) {
  EXPECT_EQ(only(problems_of(base_text + "grid{ recursion_depth: 7 }\n")),
            "t.conf:15:24: grid.recursion_depth = 7: out of range; expected icosahedron subdivisions, an integer in "
            "[0, 6]");
  EXPECT_EQ(only(scene_problems(edit("duration: 2", "duration: 0", scene_text))),
            "t.scene:2:13: scene.duration = 0: out of range; expected a duration in s, > 0 and <= 3600");
  EXPECT_EQ(only(problems_of(base_text + "grid{ recursion_depth: deep }\n")),
            "t.conf:15:24: grid.recursion_depth = deep: not a number; expected icosahedron subdivisions, an integer "
            "in [0, 6]");
  EXPECT_EQ(only(scene_problems(edit("duration: 2", "duration: long", scene_text))),
            "t.scene:2:13: scene.duration = long: not a number; expected a duration in s, > 0 and <= 3600");
  EXPECT_EQ(only(problems_of(base_text + "grid{ recursion_depth: 2.5 }\n")),
            "t.conf:15:24: grid.recursion_depth = 2.5: not an integer; expected icosahedron subdivisions, an integer "
            "in [0, 6]");
  EXPECT_EQ(only(scene_problems(edit("duration: 2", "duration: 2 diffuse{ directions: 2.5 }", scene_text))),
            "t.scene:2:36: scene.diffuse.directions = 2.5: not an integer; expected a whole number in [1, 4096]");
  // A key written as a block, and the reverse.
  EXPECT_EQ(only(problems_of(base_text + "grid{ recursion_depth{ } }\n")),
            "t.conf:15:7: grid.recursion_depth: 'recursion_depth' is a key: write 'recursion_depth: VALUE', not a "
            "block");
  EXPECT_EQ(only(scene_problems(edit("duration: 2", "duration{ }", scene_text))),
            "t.scene:2:3: scene.duration: 'duration' is a key: write 'duration: VALUE', not a block");
  EXPECT_EQ(only(problems_of(base_text + "grid: 4\n")),
            "t.conf:15:1: grid = 4: 'grid' must be a block, grid{ ... }, not a key with a value");
  EXPECT_EQ(only(scene_problems(edit("duration: 2", "room: 4", scene_text))),
            "t.scene:2:3: scene.room = 4: 'room' must be a block, room{ ... }, not a key with a value");
  // A word out of a set.
  EXPECT_EQ(only(problems_of(base_text + "beamformer{ domain: tme }\n")),
            "t.conf:15:21: beamformer.domain = tme: expected one of: frequency, time; did you mean 'time'?");
  EXPECT_EQ(only(scene_problems(edit("signal: white", "signal: whte", scene_text))),
            "t.scene:3:21: scene.source_1.signal = whte: expected one of: white, pink, tone, speech, file, fan, slam, "
            "tts; did you mean 'white'?");
}

TEST(schema, missing_required_entries_have_one_wording) {
  EXPECT_EQ(only(problems_of(edit(" posz: 0 }\n  micro_2", " }\n  micro_2"))),
            "t.conf:5:3: jack.micro_1.posz: missing required key 'posz' in jack.micro_1; expected a coordinate in "
            "metres (a finite number)");
  EXPECT_EQ(only(scene_problems(edit(" z: 0 }", " }", scene_text))),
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

TEST(diagnostics, printable_escapes_control_bytes_and_invalid_utf8_and_cuts_long_text) {
  using earshot::printable;
  // The terminal escape injection of issue 16: set the title, ring, clear the screen.
  EXPECT_EQ(printable("\x1b]0;TITLE\x07\x1b[2J"), "\\e]0;TITLE\\x07\\e[2J");
  EXPECT_EQ(printable("a\nb\tc\rd\x7f"), "a\\nb\\tc\\rd\\x7f");
  EXPECT_EQ(printable(std::string("nul\0!", 5)), "nul\\x00!");
  // Valid UTF-8 stays; invalid bytes, overlong forms, surrogates and cut sequences are escaped; C1 controls too.
  EXPECT_EQ(printable("caf\xc3\xa9 \xe2\x80\x94 \xf0\x9f\x8e\xa4"), "caf\xc3\xa9 \xe2\x80\x94 \xf0\x9f\x8e\xa4");
  EXPECT_EQ(printable("\xff\xfe"), "\\xff\\xfe");
  EXPECT_EQ(printable("\xc0\xaf"), "\\xc0\\xaf");           // overlong '/'
  EXPECT_EQ(printable("\xed\xa0\x80"), "\\xed\\xa0\\x80");  // a surrogate
  EXPECT_EQ(printable("ab\xe2\x80"), "ab\\xe2\\x80");       // cut short
  EXPECT_EQ(printable("\xc2\x9b"
                      "31m"),
            "\\u009b31m");  // C1 CSI
  // Long text: cut at a character boundary, "..." included in the limit.
  const std::string cut = printable(std::string(2000000, 'x'));
  EXPECT_EQ(cut.size(), 200u);
  EXPECT_EQ(cut.substr(197), "...");
  // The cut never leaves half of the two-byte character that straddles the limit.
  EXPECT_EQ(printable(std::string(196, 'a') + "\xc3\xa9" + std::string(10, 'b'), 200), std::string(196, 'a') + "...");
  std::string e_acute;
  for (int i = 0; i < 150; ++i) e_acute += "\xc3\xa9";
  const std::string halves = printable(e_acute, 10);
  EXPECT_EQ(halves, "\xc3\xa9\xc3\xa9\xc3\xa9...");  // never half a character
  EXPECT_EQ(printable("short", 200), "short");
  // A diagnostic escapes every part of its line.
  const diagnostic d{"f\x1b.conf", 1, 2, "k\n", "v\x07", "bad \x1b[2J"};
  EXPECT_EQ(d.to_string(), "f\\e.conf:1:2: k\\n = v\\x07: bad \\e[2J");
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

// array.hemisphere (core/fold.hpp): a word from the list, and one that can resolve the array's own ambiguity.
TEST(config, hemisphere_must_be_known_and_able_to_resolve_the_array) {
  const std::string flat = edit("micro_4{ posx: 0 posy: 0 posz: 0.1 }", "micro_4{ posx: 0 posy: -0.1 posz: 0 }");
  EXPECT_EQ(load_text(flat + "array{ hemisphere: lower }\n").hemisphere, "lower");
  EXPECT_EQ(load_text(flat).hemisphere, "auto");
  expect_problem(problems_of(flat + "array{ hemisphere: uper }\n"), 15, 20, "array.hemisphere", "uper",
                 "did you mean 'upper'?");
  // The board lies flat (its normal is z): front cannot tell a point above it from its mirror below.
  expect_problem(problems_of(flat + "array{ hemisphere: front }\n"), 15, 20, "array.hemisphere", "front",
                 "expected none, auto or a direction within 60 degrees of the plane's normal");
}

// The shipped configs of off-the-shelf boards (docs/arrays.md): each loads as it is, holds the documented number
// of microphones, and is the shape the table says, folded into the half the table says.
TEST(config, shipped_array_configs_load_with_their_shape_and_half) {
  using earshot::ambiguity_fold;
  using earshot::array_shape;
  using earshot::load_settings;
  struct expected {
    const char* name;
    int mics;
    array_shape shape;
    const char* half;
  };
  const expected rows[] = {
      {"respeaker_4mic", 4, array_shape::planar, "upper"},   {"respeaker_6mic", 6, array_shape::planar, "upper"},
      {"respeaker_usb_v2", 4, array_shape::planar, "upper"}, {"matrix_voice", 8, array_shape::planar, "upper"},
      {"matrix_creator", 8, array_shape::planar, "upper"},   {"minidsp_uma8", 7, array_shape::planar, "upper"},
      {"minidsp_uma16", 16, array_shape::planar, "upper"},   {"ps3_eye", 4, array_shape::linear, "front"}};
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(source_path("configs/arrays")))
    files += e.path().extension() == ".conf";
  EXPECT_EQ(files, std::size(rows)) << "a shipped config without a row here (or a row without its file)";
  for (const auto& r : rows) {
    const settings s = load_settings(source_path(std::string("configs/arrays/") + r.name + ".conf"));
    EXPECT_EQ(s.num_channels, r.mics) << r.name;
    EXPECT_EQ(s.array_name, r.name);
    const ambiguity_fold f(s.mics_array_frame(), s.hemisphere);
    EXPECT_EQ(f.shape(), r.shape) << r.name;
    EXPECT_EQ(f.assumed(), r.half) << r.name;
  }
}
