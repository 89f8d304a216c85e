// SPDX-License-Identifier: MIT
// Unit tests for the tracking scores of `earshot eval` (eval.hpp track_report): hand-made truth and frame lines
// with known detections, errors, id switches, false tracks and OSPA values.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "earshot/core/error.hpp"
#include "earshot/core/geometry.hpp"
#include "earshot/eval/eval.hpp"

namespace {

using earshot::from_spherical_deg;
using earshot::vec3;
using nlohmann::json;
namespace ev = earshot::eval;

struct trk {
  long long id;
  double az, el;
};

std::string frame(double t, const std::vector<trk>& tracks) {
  json jt = json::array();
  for (const auto& k : tracks)
    jt.push_back(json{{"id", k.id}, {"azimuth", k.az}, {"elevation", k.el}, {"distance", 2}});
  return json{{"type", "frame"}, {"t", t}, {"active", !tracks.empty()}, {"estimate", nullptr}, {"tracks", jt}}.dump() +
         "\n";
}

json fixed_source(int id, double az, json active) {
  const vec3 p = from_spherical_deg(az, 0, 2);
  return json{{"id", id},
              {"positions", json::array({json{{"t", 0.0}, {"x", p.x}, {"y", p.y}, {"z", p.z}},
                                         json{{"t", 10.0}, {"x", p.x}, {"y", p.y}, {"z", p.z}}})},
              {"changes", json::array()},
              {"active", std::move(active)}};
}

ev::report run(const json& truth, const std::string& lines) {
  std::istringstream in(lines);
  return ev::evaluate(truth, in, {});
}

}  // namespace

TEST(eval_tracks, detection_error_id_switches_and_false_tracks) {
  const json truth{{"duration", 10.0},
                   {"sources", json::array({fixed_source(1, 0, json::array({json::array({0.0, 5.0})})),
                                            fixed_source(2, 90, json::array({json::array({2.0, 5.0})}))})}};
  std::string lines;
  for (int i = 0; i < 100; ++i) {
    const double t = 0.05 + 0.1 * i;
    std::vector<trk> tracks;
    if (t < 3) tracks.push_back({1, 2, 0});
    if (t >= 3 && t <= 5) tracks.push_back({3, 1, 0});  // source 1 changes track: one id switch
    if (t >= 2.5 && t <= 5) tracks.push_back({2, 95, 0});
    if (t >= 7 && t <= 8) tracks.push_back({9, -90, 0});  // in the silence: a false track
    if (t < 1) tracks.push_back({4, -140, 0});            // never near a source, but not in silence
    lines += frame(t, tracks);
  }
  lines += json{{"type", "end"}, {"hop_s", 0.1}}.dump() + "\n";
  const ev::report r = run(truth, lines);
  const ev::track_report& t = r.tracks;
  ASSERT_EQ(t.sources.size(), 2u);
  const auto& s1 = t.sources[0];
  const auto& s2 = t.sources[1];
  EXPECT_EQ(s1.id, 1);
  EXPECT_EQ(s1.active_frames, 50u);  // t = 0.05 ... 4.95
  EXPECT_EQ(s1.tracked_frames, 50u);
  EXPECT_DOUBLE_EQ(s1.detection_rate, 1.0);
  EXPECT_NEAR(s1.median_deg, 2.0, 1e-9);  // 30 frames at 2 degrees, 20 at 1 degree
  EXPECT_EQ(s1.id_switches, 1u);
  EXPECT_EQ(s1.track_ids, (std::vector<long long>{1, 3}));
  EXPECT_EQ(s2.active_frames, 30u);  // t = 2.05 ... 4.95
  EXPECT_EQ(s2.tracked_frames, 25u);
  EXPECT_NEAR(s2.detection_rate, 25.0 / 30.0, 1e-12);
  EXPECT_NEAR(s2.median_deg, 5.0, 1e-9);
  EXPECT_EQ(s2.id_switches, 0u);
  EXPECT_EQ(t.distinct_tracks, 5u);
  EXPECT_EQ(t.unassigned_tracks, 2u);  // 4 and 9
  EXPECT_EQ(t.false_tracks, 1u);       // 9 only: 4 is not on a truth-silent frame
  // Silent frames: t in (5.1, 10): 5.15 ... 9.95, 49 frames of 0.1 s.
  EXPECT_NEAR(t.silent_minutes, 4.9 / 60.0, 1e-9);
  EXPECT_NEAR(t.false_tracks_per_minute, 60.0 / 4.9, 1e-9);
  const json j = r.to_json();
  ASSERT_TRUE(j.contains("tracks"));
  EXPECT_EQ(j["tracks"]["sources"][0]["id_switches"].get<int>(), 1);
  EXPECT_NEAR(j["tracks"]["false_tracks_per_minute"].get<double>(), 60.0 / 4.9, 1e-9);
  const std::string table = r.to_table();
  EXPECT_NE(table.find("id switches"), std::string::npos);
  EXPECT_NE(table.find("false tracks: 1"), std::string::npos) << table;
}

TEST(eval_tracks, gate_and_one_to_one_assignment) {
  const json truth{{"sources", json::array({fixed_source(1, 0, json::array({json::array({0.0, 10.0})})),
                                            fixed_source(2, 20, json::array({json::array({0.0, 10.0})}))})}};
  // One track between both sources, another 40 degrees from source 2 (beyond the 30 degree gate).
  std::string lines;
  for (int i = 0; i < 10; ++i) lines += frame(0.5 + i, {{1, 8, 0}, {2, 60, 0}});
  const ev::report r = run(truth, lines);
  // Track 1 goes to one source only: the one it is nearest to (8 < 12 degrees).
  EXPECT_DOUBLE_EQ(r.tracks.sources[0].detection_rate, 1.0);
  EXPECT_NEAR(r.tracks.sources[0].median_deg, 8.0, 1e-9);
  EXPECT_DOUBLE_EQ(r.tracks.sources[1].detection_rate, 0.0);
  EXPECT_EQ(r.tracks.unassigned_tracks, 1u);
}

TEST(eval_tracks, crossing_tracks_keep_their_sources) {
  // Two sources cross; the tracks follow them, but at the crossing the other track is momentarily nearer.
  const vec3 a0 = from_spherical_deg(-10, 0, 2), a1 = from_spherical_deg(10, 0, 2);
  auto moving = [](int id, vec3 p0, vec3 p1) {
    return json{{"id", id},
                {"positions", json::array({json{{"t", 0.0}, {"x", p0.x}, {"y", p0.y}, {"z", p0.z}},
                                           json{{"t", 2.0}, {"x", p1.x}, {"y", p1.y}, {"z", p1.z}}})},
                {"changes", json::array()},
                {"active", json::array({json::array({0.0, 2.0})})}};
  };
  const json truth{{"sources", json::array({moving(1, a0, a1), moving(2, a1, a0)})}};
  std::string lines;
  for (int i = 0; i < 20; ++i) {
    const double t = 0.05 + 0.1 * i;
    const double az = -10 + 10 * t;            // source 1's azimuth
    const double lag = (i == 10) ? 1.5 : 0.0;  // at the crossing both lag: each is nearer the other source
    lines += frame(t, {{1, az - lag, 0}, {2, -az + lag, 0}});
  }
  const ev::report r = run(truth, lines);
  EXPECT_EQ(r.tracks.sources[0].id_switches, 0u);
  EXPECT_EQ(r.tracks.sources[1].id_switches, 0u);
  EXPECT_EQ(r.tracks.sources[0].track_ids, (std::vector<long long>{1}));
}

TEST(eval_tracks, ospa_with_cutoff_30_order_1) {
  const json truth{{"sources", json::array({fixed_source(1, 0, json::array({json::array({0.0, 10.0})}))})}};
  auto ospa_of = [&](const std::vector<trk>& tracks) { return run(truth, frame(1.0, tracks)).tracks.ospa_deg; };
  EXPECT_NEAR(ospa_of({}), 30.0, 1e-9);                        // missed: the cutoff
  EXPECT_NEAR(ospa_of({{1, 10, 0}}), 10.0, 1e-9);              // the angle
  EXPECT_NEAR(ospa_of({{1, 10, 0}, {2, 50, 0}}), 20.0, 1e-9);  // (10 + 30) / 2
  EXPECT_NEAR(ospa_of({{1, 45, 0}}), 30.0, 1e-9);              // capped
  // No source, no track: 0; a track in silence: the cutoff.
  const json quiet{{"sources", json::array({fixed_source(1, 0, json::array())})}};
  EXPECT_NEAR(run(quiet, frame(1.0, {})).tracks.ospa_deg, 0.0, 1e-12);
  EXPECT_NEAR(run(quiet, frame(1.0, {{3, 0, 0}})).tracks.ospa_deg, 30.0, 1e-12);
}

TEST(eval_tracks, malformed_tracks_are_reported_with_their_line) {
  const json truth{{"sources", json::array({fixed_source(1, 0, json::array())})}};
  const std::string bad =
      json{{"type", "frame"}, {"t", 1.0}, {"active", false}, {"tracks", json::array({json{{"x", 1}}})}}.dump() + "\n";
  try {
    run(truth, bad);
    FAIL() << "expected an input_error";
  } catch (const earshot::input_error& e) {
    ASSERT_FALSE(e.problems().empty());
    EXPECT_EQ(e.problems()[0].line, 1);
    EXPECT_EQ(e.problems()[0].key_path, "tracks[0]");
  }
  // Lines without "tracks" (older runs) score as no tracks.
  const std::string old = json{{"type", "frame"}, {"t", 1.0}, {"active", false}}.dump() + "\n";
  EXPECT_EQ(run(truth, old).tracks.distinct_tracks, 0u);
}
