// SPDX-License-Identifier: MIT
// Unit tests for `earshot eval` scoring: hand-made truth and frame lines with known errors.
#include <cmath>
#include <optional>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "earshot/core/error.hpp"
#include "earshot/core/geometry.hpp"
#include "earshot/eval/eval.hpp"

namespace {

using earshot::from_spherical_deg;
using earshot::vec3;
using nlohmann::json;
namespace ev = earshot::eval;

json point(vec3 p) {
  return json{{"x", p.x},
              {"y", p.y},
              {"z", p.z},
              {"azimuth", earshot::azimuth_deg(p)},
              {"elevation", earshot::elevation_deg(p)},
              {"distance", earshot::norm(p)}};
}

/// One frame line. Peak and estimate are given as (azimuth, elevation, distance).
std::string frame(double t, bool active, std::optional<vec3> peak_aed, std::optional<vec3> est_aed = std::nullopt) {
  json j{{"type", "frame"}, {"frame", static_cast<int>(std::lround(t * 100))}, {"t", t}, {"active", active}};
  if (peak_aed) {
    json p = point(from_spherical_deg(peak_aed->x, peak_aed->y, peak_aed->z));
    p["energy"] = 1.0;
    j["peak"] = p;
  }
  j["estimate"] = est_aed ? point(from_spherical_deg(est_aed->x, est_aed->y, est_aed->z)) : json(nullptr);
  return j.dump() + "\n";
}

/// A source fixed at (azimuth, elevation, distance), sampled at t = 0 and t = 10 s.
json fixed_source(int id, double az, double el, double dist, json active) {
  const vec3 p = from_spherical_deg(az, el, dist);
  return json{{"id", id},
              {"signal", "white"},
              {"positions", json::array({json{{"t", 0.0}, {"x", p.x}, {"y", p.y}, {"z", p.z}},
                                         json{{"t", 10.0}, {"x", p.x}, {"y", p.y}, {"z", p.z}}})},
              {"changes", json::array()},
              {"active", std::move(active)}};
}

json truth_of(json sources) {
  return json{{"sample_rate", 48000}, {"duration", 10.0}, {"num_channels", 6}, {"speed_of_sound", 343},
              {"sources", std::move(sources)}};
}

ev::report run(const json& truth, const std::string& lines, const ev::options& opt = {}) {
  std::istringstream in(lines);
  return ev::evaluate(truth, in, opt);
}

/// Every number anywhere in j is finite.
bool all_finite(const json& j) {
  if (j.is_number_float()) return std::isfinite(j.get<double>());
  if (j.is_structured())
    for (const auto& v : j)
      if (!all_finite(v)) return false;
  return true;
}

TEST(eval, median_p90_and_within_10_of_known_errors) {
  const json truth = truth_of(json::array({fixed_source(1, 0, 0, 2.0, json::array({json::array({0.0, 10.0})}))}));
  // Peak errors (azimuth offsets at elevation 0, so the 3-D angle equals the offset): 1..9 and 20 degrees.
  // Estimate: always 5 degrees off in azimuth, 0.25 m too far.
  std::string lines = "{\"type\":\"stats\",\"frames\":0}\n\n";
  const double errors[] = {3, 1, 20, 2, 9, 4, 5, 8, 6, 7};
  for (int i = 0; i < 10; ++i)
    lines += frame(1.0 + 0.5 * i, true, vec3{errors[i], 0, 2.5}, vec3{-5.0, 0, 2.25});
  lines += "{\"type\":\"end\"}\n";
  const ev::report r = run(truth, lines);
  EXPECT_EQ(r.frames, 10u);
  EXPECT_EQ(r.mode, "angle");
  ASSERT_EQ(r.peak.count, 10u);
  EXPECT_NEAR(r.peak.median_deg, 5.5, 1e-9);
  EXPECT_NEAR(r.peak.p90_deg, 9.0 + 0.1 * (20.0 - 9.0), 1e-9);  // h = 0.9 * 9 = 8.1
  EXPECT_NEAR(r.peak.within_10_deg, 0.9, 1e-12);
  EXPECT_NEAR(r.peak.median_distance_error_m, 0.5, 1e-9);
  EXPECT_DOUBLE_EQ(r.peak.right_sphere, -1.0);
  ASSERT_EQ(r.estimate.count, 10u);
  EXPECT_NEAR(r.estimate.median_deg, 5.0, 1e-9);
  EXPECT_NEAR(r.estimate.p90_deg, 5.0, 1e-9);
  EXPECT_NEAR(r.estimate.within_10_deg, 1.0, 1e-12);
  EXPECT_NEAR(r.estimate.median_distance_error_m, 0.25, 1e-9);
  EXPECT_NEAR(r.detection_rate, 1.0, 1e-12);
}

TEST(eval, null_estimate_is_not_scored_but_peak_is) {
  const json truth = truth_of(json::array({fixed_source(1, 0, 0, 1.0, json::array({json::array({0.0, 10.0})}))}));
  std::string lines = frame(1.0, true, vec3{2, 0, 1}) + frame(1.1, true, vec3{4, 0, 1}) +
                      frame(1.2, true, vec3{6, 0, 1}, vec3{1, 0, 1});
  const ev::report r = run(truth, lines);
  EXPECT_EQ(r.peak.count, 3u);
  EXPECT_NEAR(r.peak.median_deg, 4.0, 1e-9);
  EXPECT_EQ(r.estimate.count, 1u);
  EXPECT_NEAR(r.estimate.median_deg, 1.0, 1e-9);
}

TEST(eval, detection_rate_and_false_activity_with_edge_margin) {
  const json truth = truth_of(json::array({fixed_source(1, 0, 0, 1.0, json::array({json::array({1.0, 3.0})}))}));
  std::string lines;
  lines += frame(0.50, true, vec3{0, 0, 1});   // silent, flagged: false activity
  lines += frame(0.95, true, vec3{0, 0, 1});   // 0.05 s from the edge: neither
  lines += frame(1.50, true, vec3{0, 0, 1});   // active, detected
  lines += frame(2.00, true, vec3{0, 0, 1});   // active, detected
  lines += frame(2.50, false, vec3{0, 0, 1});  // active, missed (and not scored)
  lines += frame(3.05, false, vec3{0, 0, 1});  // neither
  lines += frame(4.00, false, vec3{0, 0, 1});  // silent
  lines += frame(4.50, false, vec3{0, 0, 1});  // silent
  const ev::report r = run(truth, lines);
  EXPECT_EQ(r.frames, 8u);
  EXPECT_EQ(r.truth_active_frames, 3u);
  EXPECT_EQ(r.truth_silent_frames, 3u);
  EXPECT_NEAR(r.detection_rate, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(r.false_activity, 1.0 / 3.0, 1e-12);
  EXPECT_EQ(r.peak.count, 2u);
}

TEST(eval, settle_windows_from_end_line_skip_frames_near_a_change) {
  // Hop at 2.5 s from azimuth 0 to azimuth 90 (the sample at 2.5 already holds the new position).
  const vec3 a = from_spherical_deg(0, 0, 1), b = from_spherical_deg(90, 0, 1);
  json src{{"id", 1},
           {"positions", json::array({json{{"t", 0.0}, {"x", a.x}, {"y", a.y}, {"z", a.z}},
                                      json{{"t", 2.0}, {"x", a.x}, {"y", a.y}, {"z", a.z}},
                                      json{{"t", 2.5}, {"x", b.x}, {"y", b.y}, {"z", b.z}},
                                      json{{"t", 5.0}, {"x", b.x}, {"y", b.y}, {"z", b.z}}})},
           {"changes", json::array({2.5})},
           {"active", json::array({json::array({0.0, 5.0})})}};
  const json truth = truth_of(json::array({src}));
  // frame_s 0.12: peak skipped when a change is within 0.06 s of t. Estimate settle: 10 * 0.01 + 0.06 = 0.16 s.
  std::string lines;
  lines += frame(2.00, true, vec3{0, 0, 1}, vec3{0, 0, 1});     // both scored, error 0
  lines += frame(2.445, true, vec3{45, 0, 1}, vec3{45, 0, 1});  // both skipped (a 0.1 s window would score it)
  lines += frame(2.46, true, vec3{45, 0, 1}, vec3{45, 0, 1});  // both skipped (would be 45 degrees)
  lines += frame(2.60, true, vec3{90, 0, 1}, vec3{30, 0, 1});  // peak scored; estimate still settling
  lines += frame(2.70, true, vec3{90, 0, 1}, vec3{90, 0, 1});  // both scored
  lines += "{\"type\":\"end\",\"hop_s\":0.01,\"frame_s\":0.12,\"average_n\":10}\n";
  const ev::report r = run(truth, lines);
  EXPECT_NEAR(r.peak_settle_s, 0.12, 1e-12);
  EXPECT_NEAR(r.estimate_settle_s, 0.16, 1e-12);
  EXPECT_EQ(r.peak.count, 3u);
  EXPECT_EQ(r.peak.settle_skipped, 2u);
  EXPECT_NEAR(r.peak.p90_deg, 0.0, 1e-9);
  EXPECT_EQ(r.estimate.count, 2u);
  EXPECT_EQ(r.estimate.settle_skipped, 3u);
  EXPECT_NEAR(r.estimate.p90_deg, 0.0, 1e-9);

  // Without an end line the defaults apply (0.1 s peak window, 1 s estimate settle).
  std::string no_end = lines.substr(0, lines.rfind("{\"type\":\"end\""));
  const ev::report d = run(truth, no_end);
  EXPECT_NEAR(d.peak_settle_s, 0.1, 1e-12);
  EXPECT_NEAR(d.estimate_settle_s, 1.0, 1e-12);
  EXPECT_EQ(d.estimate.count, 2u);   // t = 2.0 and 2.445 (0.055 s before the change: outside the 0.05 s half window)
  EXPECT_EQ(d.peak.settle_skipped, 1u);  // only t = 2.46
  // Explicit options override the end line.
  ev::options opt;
  opt.peak_settle_s = 0.0;
  opt.estimate_settle_s = 0.0;
  const ev::report o = run(truth, lines, opt);
  EXPECT_EQ(o.peak.count, 5u);
  EXPECT_EQ(o.estimate.count, 5u);
  EXPECT_NEAR(o.peak.median_deg, 0.0, 1e-9);  // errors 0, 45, 45, 0, 0: frames before 2.5 s scored against azimuth 0
}

TEST(eval, truth_interpolates_linearly_but_never_across_a_change) {
  // Samples at 0, 1, 2, 3 s; moving linearly from y = 0 to y = 1 between 0 and 1 s; hop at 2.5 s between the
  // samples at 2 s (azimuth 0) and 3 s (azimuth 90).
  json src{{"id", 1},
           {"positions", json::array({json{{"t", 0.0}, {"x", 1.0}, {"y", 0.0}, {"z", 0.0}},
                                      json{{"t", 1.0}, {"x", 1.0}, {"y", 1.0}, {"z", 0.0}},
                                      json{{"t", 2.0}, {"x", 1.0}, {"y", 0.0}, {"z", 0.0}},
                                      json{{"t", 3.0}, {"x", 0.0}, {"y", 1.0}, {"z", 0.0}}})},
           {"changes", json::array({2.5})},
           {"active", json::array({json::array({0.0, 3.0})})}};
  const json truth = truth_of(json::array({src}));
  ev::options opt;
  opt.peak_settle_s = 0.1;
  opt.estimate_settle_s = 0.1;
  const double az_mid = earshot::rad_to_deg(std::atan2(0.5, 1.0));  // (1, 0.5, 0) at t = 0.5
  std::string lines = frame(0.5, true, vec3{az_mid, 0, 1.118}) +  // interpolated truth
                      frame(2.2, true, vec3{0, 0, 1}) +           // before the hop: the old position
                      frame(2.8, true, vec3{90, 0, 1});           // after the hop: the new position
  const ev::report r = run(truth, lines, opt);
  ASSERT_EQ(r.peak.count, 3u);
  EXPECT_NEAR(r.peak.p90_deg, 0.0, 1e-6);
}

TEST(eval, error_is_taken_to_the_nearest_active_source) {
  const json active = json::array({json::array({0.0, 10.0})});
  const json truth = truth_of(json::array({fixed_source(1, 0, 0, 1.0, active), fixed_source(2, 90, 0, 1.0, active),
                                           fixed_source(3, 86, 0, 1.0, json::array({json::array({8.0, 9.0})}))}));
  // The peak at 85 degrees is 5 from source 2 (source 3, 1 degree away, is silent at t = 1).
  const ev::report r = run(truth, frame(1.0, true, vec3{85, 0, 1}, vec3{3, 0, 1}));
  ASSERT_EQ(r.peak.count, 1u);
  EXPECT_NEAR(r.peak.median_deg, 5.0, 1e-9);
  EXPECT_NEAR(r.estimate.median_deg, 3.0, 1e-9);
  // At t = 8.5 source 3 is active and nearest.
  const ev::report r3 = run(truth, frame(8.5, true, vec3{85, 0, 1}));
  EXPECT_NEAR(r3.peak.median_deg, 1.0, 1e-9);
}

TEST(eval, azimuth_only_ignores_elevation_and_wraps) {
  const json active = json::array({json::array({0.0, 10.0})});
  const json truth = truth_of(json::array({fixed_source(1, 30, 20, 1.0, active)}));
  // Mirrored in elevation and 5 degrees off in azimuth.
  const std::string lines = frame(1.0, true, vec3{35, -20, 1});
  ev::options opt;
  opt.azimuth_only = true;
  const ev::report r = run(truth, lines, opt);
  EXPECT_EQ(r.mode, "azimuth");
  EXPECT_NEAR(r.peak.median_deg, 5.0, 1e-9);
  EXPECT_GT(run(truth, lines).peak.median_deg, 35.0);  // the 3-D angle sees the elevation mirror

  const json back = truth_of(json::array({fixed_source(1, 178, 0, 1.0, active)}));
  EXPECT_NEAR(run(back, frame(1.0, true, vec3{-177, 0, 1}), opt).peak.median_deg, 5.0, 1e-9);
  const json back_neg = truth_of(json::array({fixed_source(1, -177, 0, 1.0, active)}));
  EXPECT_NEAR(run(back_neg, frame(1.0, true, vec3{178, 0, 1}), opt).peak.median_deg, 5.0, 1e-9);
}

TEST(eval, axis_mode_compares_angles_to_the_line) {
  const json active = json::array({json::array({0.0, 10.0})});
  // Truth at 60 degrees from the x axis (azimuth 60 in the horizontal plane).
  const json truth = truth_of(json::array({fixed_source(1, 60, 0, 1.0, active)}));
  ev::options opt;
  opt.line_axis = vec3{1, 0, 0};
  // Same cone around x (azimuth 0 would be wrong; this point has angle 60 to x but points upward): error 0.
  const vec3 on_cone{0.5, 0.0, std::sqrt(0.75)};
  const std::string lines =
      frame(1.0, true, vec3{earshot::azimuth_deg(on_cone), earshot::elevation_deg(on_cone), 1}) +
      frame(1.1, true, vec3{64, 0, 1}) + frame(1.2, true, vec3{64, 0, 1});
  const ev::report r = run(truth, lines, opt);
  EXPECT_EQ(r.mode, "axis");
  ASSERT_EQ(r.peak.count, 3u);
  EXPECT_NEAR(r.peak.median_deg, 4.0, 1e-9);
  EXPECT_NEAR(r.peak.within_10_deg, 1.0, 1e-12);
  EXPECT_GT(run(truth, lines).peak.p90_deg, 50.0);  // 3-D angle: the on-cone point is 60 degrees away

  opt.azimuth_only = true;
  EXPECT_THROW(run(truth, lines, opt), earshot::input_error);
}

TEST(eval, right_sphere_share) {
  const json truth = truth_of(
      json::array({fixed_source(1, 0, 0, 1.9, json::array({json::array({0.0, 10.0})}))}));  // nearest sphere: 2
  std::string lines = frame(1.0, true, vec3{0, 0, 2.0}) +  // sphere 2: right
                      frame(1.1, true, vec3{0, 0, 1.2}) +  // sphere 1: wrong
                      frame(1.2, true, vec3{0, 0, 3.0}) +  // sphere 2: right
                      frame(1.3, true, vec3{0, 0, 8.0});   // sphere 8: wrong
  ev::options opt;
  opt.radii_m = {0.5, 1.0, 2.0, 8.0};
  const ev::report r = run(truth, lines, opt);
  EXPECT_NEAR(r.peak.right_sphere, 0.5, 1e-12);
  EXPECT_NEAR(r.peak.median_distance_error_m, (0.7 + 1.1) / 2, 1e-9);  // errors 0.1, 0.7, 1.1, 6.1
  EXPECT_TRUE(r.to_json()["peak"]["right_sphere"].is_number());
  const ev::report none = run(truth, lines);
  EXPECT_DOUBLE_EQ(none.peak.right_sphere, -1.0);
  EXPECT_TRUE(none.to_json()["peak"]["right_sphere"].is_null());
}

TEST(eval, to_json_has_no_nan_for_empty_sets) {
  const json truth = truth_of(json::array({fixed_source(1, 0, 0, 1.0, json::array({json::array({5.0, 6.0})}))}));
  ev::options opt;
  opt.radii_m = {1.0, 2.0};
  const ev::report r = run(truth, frame(1.0, false, vec3{0, 0, 1}) + frame(2.0, false, vec3{0, 0, 1}), opt);
  const json j = r.to_json();
  EXPECT_TRUE(all_finite(j)) << j.dump();
  EXPECT_EQ(j["frames"], 2);
  EXPECT_EQ(j["truth_silent_frames"], 2);
  EXPECT_EQ(j["false_activity"], 0.0);
  EXPECT_TRUE(j["detection_rate"].is_null());  // no truth-active frames
  for (const char* kind : {"peak", "estimate"}) {
    EXPECT_EQ(j[kind]["count"], 0);
    for (const char* k : {"median_deg", "p90_deg", "within_10_deg", "median_distance_error_m", "right_sphere"})
      EXPECT_TRUE(j[kind][k].is_null()) << kind << "." << k;
  }
  // No frames at all.
  const json e = run(truth, "").to_json();
  EXPECT_TRUE(all_finite(e));
  EXPECT_TRUE(e["false_activity"].is_null());
  EXPECT_EQ(e["mode"], "angle");
  EXPECT_FALSE(e.dump().find("NaN") != std::string::npos);
}

TEST(eval, malformed_lines_name_the_line_and_what_was_expected) {
  const json truth = truth_of(json::array({fixed_source(1, 0, 0, 1.0, json::array({json::array({0.0, 10.0})}))}));
  // Line 2 is blank (skipped, but counted).
  const std::string lines = frame(1.0, true, vec3{0, 0, 1}) + "\n" + "{\"type\":\"frame\",\"t\":1.1,\"act\n" +
                            "{\"type\":\"frame\",\"t\":1.2,\"peak\":null}\n" + "[1,2]\n" +
                            "{\"type\":\"frame\",\"t\":1.3,\"active\":true,\"peak\":{\"x\":1}}\n";
  ev::options opt;
  opt.estimates_name = "run.jsonl";
  try {
    run(truth, lines, opt);
    FAIL() << "expected input_error";
  } catch (const earshot::input_error& e) {
    const auto& p = e.problems();
    ASSERT_EQ(p.size(), 4u) << e.what();
    EXPECT_EQ(p[0].file, "run.jsonl");
    EXPECT_EQ(p[0].line, 3);
    EXPECT_NE(p[0].message.find("not valid JSON"), std::string::npos) << p[0].message;
    EXPECT_EQ(p[1].line, 4);
    EXPECT_EQ(p[1].key_path, "active");
    EXPECT_NE(p[1].message.find("true or false"), std::string::npos);
    EXPECT_EQ(p[2].line, 5);
    EXPECT_NE(p[2].message.find("\"type\""), std::string::npos);
    EXPECT_EQ(p[3].line, 6);
    EXPECT_EQ(p[3].key_path, "peak");
    EXPECT_NE(std::string(e.what()).find("run.jsonl:3"), std::string::npos) << e.what();
  }
}

TEST(eval, truth_missing_fields_are_input_errors) {
  json src = fixed_source(1, 0, 0, 1.0, json::array({json::array({0.0, 10.0})}));
  src.erase("positions");
  src["changes"] = json::array({"soon"});
  try {
    run(truth_of(json::array({src})), "");
    FAIL() << "expected input_error";
  } catch (const earshot::input_error& e) {
    ASSERT_EQ(e.problems().size(), 2u) << e.what();
    EXPECT_EQ(e.problems()[0].key_path, "sources[0].positions");
    EXPECT_NE(e.problems()[0].message.find("missing"), std::string::npos);
    EXPECT_EQ(e.problems()[1].key_path, "sources[0].changes[0]");
  }
  EXPECT_THROW(run(json{{"duration", 1.0}}, ""), earshot::input_error);
  json no_active = fixed_source(1, 0, 0, 1.0, json::array());
  no_active.erase("active");
  EXPECT_THROW(run(truth_of(json::array({no_active})), ""), earshot::input_error);
}

TEST(eval, table_shows_both_rows_and_the_rates) {
  const json truth = truth_of(json::array({fixed_source(1, 0, 0, 1.0, json::array({json::array({1.0, 3.0})}))}));
  const std::string lines = frame(1.5, true, vec3{5, 0, 1}, vec3{2, 0, 1}) + frame(2.0, false, vec3{5, 0, 1}) +
                            frame(5.0, true, vec3{5, 0, 1});
  const std::string t = run(truth, lines).to_table();
  EXPECT_NE(t.find("peak"), std::string::npos);
  EXPECT_NE(t.find("estimate"), std::string::npos);
  EXPECT_NE(t.find("5.00"), std::string::npos) << t;
  EXPECT_NE(t.find("2.00"), std::string::npos) << t;
  EXPECT_NE(t.find("detection rate: 50.0 % (1 of 2"), std::string::npos) << t;
  EXPECT_NE(t.find("false activity: 100.0 % (1 of 1"), std::string::npos) << t;
}

TEST(eval, per_position_breaks_down_by_segment_of_source_1) {
  const vec3 a = from_spherical_deg(0, 0, 2.0), b = from_spherical_deg(90, 10, 1.0);
  json src{{"id", 1},
           {"positions", json::array({json{{"t", 0.0}, {"x", a.x}, {"y", a.y}, {"z", a.z}},
                                      json{{"t", 2.49}, {"x", a.x}, {"y", a.y}, {"z", a.z}},
                                      json{{"t", 2.5}, {"x", b.x}, {"y", b.y}, {"z", b.z}},
                                      json{{"t", 5.0}, {"x", b.x}, {"y", b.y}, {"z", b.z}}})},
           {"changes", json::array({2.5})},
           {"active", json::array({json::array({0.0, 5.0})})}};
  json truth = truth_of(json::array({src}));
  truth["duration"] = 5.0;
  std::string lines;
  lines += frame(1.0, true, vec3{4, 0, 2.0}, vec3{3, 0, 2.5});
  lines += frame(1.5, true, vec3{4, 0, 2.0}, vec3{3, 0, 2.5});
  lines += frame(2.5, true, vec3{40, 0, 2.0}, vec3{40, 0, 2.5});  // settling: skipped
  lines += frame(4.0, true, vec3{90, 10, 1.0}, vec3{90, 17, 1.0});
  lines += frame(4.5, false, vec3{0, 0, 1.0}, vec3{0, 0, 1.0});  // not flagged active: not scored
  lines += "{\"type\":\"end\",\"hop_s\":0.01,\"frame_s\":0.1,\"average_n\":10}\n";
  std::istringstream in(lines);
  const auto rows = ev::per_position(truth, in, {});
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_NEAR(rows[0].t_start_s, 0.0, 1e-12);
  EXPECT_NEAR(rows[0].t_end_s, 2.5, 1e-12);
  EXPECT_NEAR(rows[0].azimuth_deg, 0.0, 1e-9);
  EXPECT_NEAR(rows[0].distance_m, 2.0, 1e-9);
  EXPECT_EQ(rows[0].estimate_frames, 2u);
  EXPECT_EQ(rows[0].peak_frames, 2u);
  ASSERT_TRUE(rows[0].estimate_median_deg);
  EXPECT_NEAR(*rows[0].estimate_median_deg, 3.0, 1e-9);
  EXPECT_NEAR(*rows[0].peak_median_deg, 4.0, 1e-9);
  EXPECT_NEAR(*rows[0].estimate_median_distance_error_m, 0.5, 1e-9);
  EXPECT_NEAR(rows[1].azimuth_deg, 90.0, 1e-9);
  EXPECT_NEAR(rows[1].elevation_deg, 10.0, 1e-9);
  EXPECT_NEAR(rows[1].distance_m, 1.0, 1e-9);
  EXPECT_EQ(rows[1].estimate_frames, 1u);
  EXPECT_NEAR(*rows[1].estimate_median_deg, 7.0, 1e-9);
  const std::string table = ev::per_position_table(rows);
  EXPECT_NE(table.find("90.0"), std::string::npos) << table;
  EXPECT_NE(table.find("7.0"), std::string::npos) << table;
  EXPECT_TRUE(all_finite(ev::per_position_json(rows)));

  // A segment with no frames: medians are empty, shown as "-" and null.
  std::istringstream first_only(frame(1.0, true, vec3{4, 0, 2.0}, vec3{3, 0, 2.5}));
  const auto sparse = ev::per_position(truth, first_only, {});
  ASSERT_EQ(sparse.size(), 2u);
  EXPECT_FALSE(sparse[1].estimate_median_deg.has_value());
  EXPECT_TRUE(ev::per_position_json(sparse)[1]["estimate_median_deg"].is_null());
  EXPECT_NE(ev::per_position_table(sparse).find(" -"), std::string::npos);
}

}  // namespace
