// SPDX-License-Identifier: MIT
// End to end through the real program (simulate -> run -> eval) on seeded free-field scenes: the tracking targets
// of issue 4 (particle filter, several sources). Numbers are recorded in docs/ACCURACY.md ("Tracking").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "support.hpp"

using namespace earshot;

namespace {

using nlohmann::json;

std::string roman_conf() { return test::source_path("configs/roman.conf"); }

void print(const char* what, const json& r) {
  const json& t = r["tracks"];
  for (const auto& s : t["sources"])
    std::printf("%s: source %d tracked %.3f of %d frames, median %.2f deg, p90 %.2f, id switches %d, ids %s\n", what,
                s["id"].get<int>(), s["detection_rate"].is_number() ? s["detection_rate"].get<double>() : -1.0,
                s["active_frames"].get<int>(), s["median_deg"].is_number() ? s["median_deg"].get<double>() : -1.0,
                s["p90_deg"].is_number() ? s["p90_deg"].get<double>() : -1.0, s["id_switches"].get<int>(),
                s["track_ids"].dump().c_str());
  std::printf("%s: %d track ids, %d never assigned, %d false in %.2f min of silence, OSPA %.2f deg\n", what,
              t["distinct_tracks"].get<int>(), t["unassigned_tracks"].get<int>(), t["false_tracks"].get<int>(),
              t["silent_minutes"].get<double>(), t["ospa_deg"].is_number() ? t["ospa_deg"].get<double>() : -1.0);
}

struct frame_tracks {
  double t = 0;
  std::vector<std::pair<long long, vec3>> tracks;
};

std::vector<frame_tracks> read_frames(const std::string& path) {
  std::ifstream in(path);
  std::vector<frame_tracks> out;
  std::string line;
  while (std::getline(in, line)) {
    const json j = json::parse(line);
    if (j["type"] != "frame") continue;
    frame_tracks f;
    f.t = j["t"].get<double>();
    for (const auto& k : j["tracks"])
      f.tracks.emplace_back(k["id"].get<long long>(),
                            vec3{k["x"].get<double>(), k["y"].get<double>(), k["z"].get<double>()});
    out.push_back(std::move(f));
  }
  return out;
}

json read_json(const std::string& path) {
  std::ifstream in(path);
  return json::parse(in);
}

/// The truth position of a source at t (nearest 10 ms sample).
vec3 truth_at(const json& source, double t) {
  const auto& ps = source["positions"];
  std::size_t i = static_cast<std::size_t>(std::lround(std::max(0.0, t) / 0.01));
  i = std::min(i, ps.size() - 1);
  return {ps[i]["x"].get<double>(), ps[i]["y"].get<double>(), ps[i]["z"].get<double>()};
}

/// Frame lines only (stats carry timings, which differ from run to run).
std::string frame_lines(const std::string& path) {
  std::ifstream in(path);
  std::string line, out;
  while (std::getline(in, line))
    if (line.find("\"type\":\"frame\"") != std::string::npos) out += line + "\n";
  return out;
}

std::string fixed_speech_pair(double az1, double el1, double d1, double az2, double el2, double d2, int seed) {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "scene{ duration: 15 seed: %d snr_db: 20\n"
                " source_1{ signal: speech position_1{ azimuth: %g elevation: %g distance: %g } }\n"
                " source_2{ signal: speech position_1{ azimuth: %g elevation: %g distance: %g } }\n}\n",
                seed, az1, el1, d1, az2, el2, d2);
  return buf;
}

/// Two sources on crossing arcs at 30 degrees/s (pink noise): source 1 from azimuth -75 to 75 (t = 1 ... 6 s) and
/// back (6 ... 11 s), source 2 the mirror image, both 5 degrees up, at 1.5 and 2 m. They cross at t = 3.5 and
/// 8.5 s. Waypoints every 10 degrees keep the path on the arc (a path is linear between waypoints).
std::string crossing_arcs(const char* signal, int seed) {
  std::string s = "scene{ duration: 12 seed: " + std::to_string(seed) + " snr_db: 20\n";
  for (int src = 1; src <= 2; ++src) {
    const double sign = src == 1 ? 1.0 : -1.0, dist = src == 1 ? 1.5 : 2.0;
    s += " source_" + std::to_string(src) + "{ signal: " + signal + " motion: path\n";
    for (int i = 0; i <= 30; ++i) {
      const double t = 1.0 + i / 3.0;
      const double az = t <= 6.0 ? -75.0 + 30.0 * (t - 1.0) : 75.0 - 30.0 * (t - 6.0);
      char buf[160];
      std::snprintf(buf, sizeof buf, "  position_%d{ t: %.4f azimuth: %.3f elevation: 5 distance: %g }\n", i + 1, t,
                    sign * az, dist);
      s += buf;
    }
    s += " }\n";
  }
  return s + "}\n";
}

void expect_tracked_well(const json& r, double detection, double median_deg, int max_switches) {
  for (const auto& s : r["tracks"]["sources"]) {
    SCOPED_TRACE("source " + std::to_string(s["id"].get<int>()));
    EXPECT_GE(s["detection_rate"].get<double>(), detection);
    EXPECT_LE(s["median_deg"].get<double>(), median_deg);
    EXPECT_LE(s["id_switches"].get<int>(), max_switches);
  }
}

}  // namespace

TEST(tracking, two_speech_sources_70_degrees_apart) {
  const auto dir = test::temp_dir("track-two70");
  const auto r = test::simulate_run_eval(dir, roman_conf(), fixed_speech_pair(30, 10, 1.5, -40, 0, 2.0, 5));
  print("two speech, 70 deg", r);
  ASSERT_EQ(r["tracks"]["sources"].size(), 2u);
  expect_tracked_well(r, 0.9, 3.0, 0);
  EXPECT_LE(r["tracks"]["unassigned_tracks"].get<int>(), 1);
}

TEST(tracking, two_speech_sources_43_degrees_apart_far_and_high) {
  const auto dir = test::temp_dir("track-two43");
  const auto r = test::simulate_run_eval(dir, roman_conf(), fixed_speech_pair(44.2, 21.8, 2.88, 87, 19.6, 2.84, 5));
  print("two speech, 43 deg", r);
  ASSERT_EQ(r["tracks"]["sources"].size(), 2u);
  expect_tracked_well(r, 0.9, 3.0, 0);
  EXPECT_LE(r["tracks"]["unassigned_tracks"].get<int>(), 1);
}

TEST(tracking, crossing_arcs_at_30_degrees_per_second) {
  const auto dir = test::temp_dir("track-cross");
  // Pink noise without a pause: noise reduction (on by default) would learn it as stationary noise, so the
  // crossing is tracked with the plain beamformer (the talkers above run on the defaults).
  const auto r = test::simulate_run_eval(dir, test::config_with_noise_reduction(dir, "roman.conf", false),
                                         crossing_arcs("pink", 21));
  print("crossing arcs", r);
  ASSERT_EQ(r["tracks"]["sources"].size(), 2u);
  // Two crossings: at most one id switch per crossing.
  expect_tracked_well(r, 0.9, 3.0, 2);
  // Both tracked before and after each crossing (at t = 3.5 and 8.5 s): a track within 10 degrees of each source
  // in every frame of the second before and of the second after, once 0.5 s away from the crossing.
  const json truth = read_json(dir + "/truth.json");
  const auto frames = read_frames(dir + "/out.jsonl");
  for (double crossing : {3.5, 8.5})
    for (const auto& f : frames) {
      const double d = std::abs(f.t - crossing);
      if (d < 0.5 || d > 1.5) continue;
      for (const auto& src : truth["sources"]) {
        double best = 180;
        for (const auto& [id, p] : f.tracks) best = std::min(best, angle_between_deg(p, truth_at(src, f.t)));
        EXPECT_LE(best, 10.0) << "t = " << f.t << ", source " << src["id"];
      }
    }
}

TEST(tracking, a_source_that_stops_is_removed_within_1_s_and_one_that_starts_is_tracked_within_0_3_s) {
  const auto dir = test::temp_dir("track-stopstart");
  const std::string scene =
      "scene{ duration: 12 seed: 8 snr_db: 20\n"
      " source_1{ signal: speech stop_s: 6 position_1{ azimuth: 60 elevation: 0 distance: 1.5 } }\n"
      " source_2{ signal: speech start_s: 4 position_1{ azimuth: -50 elevation: 10 distance: 2 } }\n}\n";
  const auto r = test::simulate_run_eval(dir, roman_conf(), scene);
  print("stop and start", r);
  expect_tracked_well(r, 0.9, 3.0, 0);
  const json truth = read_json(dir + "/truth.json");
  const auto frames = read_frames(dir + "/out.jsonl");
  // Source 1: its track (the one eval assigned to it) is gone within 1 s after its last sound.
  const auto& ids1 = r["tracks"]["sources"][0]["track_ids"];
  ASSERT_EQ(ids1.size(), 1u);
  const long long id1 = ids1[0].get<long long>();
  const double silent_from = truth["sources"][0]["active"].back()[1].get<double>();
  double last_seen = -1;
  for (const auto& f : frames)
    for (const auto& [id, p] : f.tracks)
      if (id == id1) last_seen = f.t;
  const double hop = frames[1].t - frames[0].t;
  std::printf("source 1 silent from %.2f s, its track last reported at %.2f s (removed %.2f s after)\n", silent_from,
              last_seen, last_seen + hop - silent_from);
  EXPECT_GT(last_seen, silent_from - 0.1);
  EXPECT_LE(last_seen + hop - silent_from, 1.0);
  // Source 2: a track within 30 degrees of it within 0.3 s of its first sound.
  const json& s2 = truth["sources"][1];
  const double onset = s2["active"][0][0].get<double>();
  double first = -1;
  for (const auto& f : frames) {
    if (f.t < onset || first >= 0) continue;
    for (const auto& [id, p] : f.tracks)
      if (angle_between_deg(p, truth_at(s2, f.t)) <= 30.0) first = f.t;
  }
  std::printf("source 2 starts at %.2f s, tracked from %.2f s (after %.2f s)\n", onset, first, first - onset);
  ASSERT_GE(first, 0.0);
  EXPECT_LE(first - onset, 0.3);
}

TEST(tracking, silence_gives_at_most_one_false_track_per_minute) {
  const auto dir = test::temp_dir("track-silence");
  // Sensor noise only for 20 s (the source sounds for the last 10 ms).
  const std::string scene =
      "scene{ duration: 20 seed: 4 snr_db: 20\n source_1{ signal: white start_s: 19.99 stop_s: 20\n"
      " position_1{ x: 1 y: 0 z: 0 } } }\n";
  const auto r = test::simulate_run_eval(dir, roman_conf(), scene);
  print("silence", r);
  ASSERT_GE(r["tracks"]["silent_minutes"].get<double>(), 0.3);
  EXPECT_LE(r["tracks"]["false_tracks_per_minute"].get<double>(), 1.0);
}

TEST(tracking, runs_repeat_exactly_with_the_same_seed) {
  const auto dir = test::temp_dir("track-repeat");
  const std::string paper_only = test::source_path("configs/paper_only.conf");
  test::simulate_run_eval(dir, paper_only, fixed_speech_pair(-120, 0, 1.2, 150, 20, 2.0, 9));
  const std::string e = test::earshot_cmd();
  std::string out;
  ASSERT_EQ(test::run_command(
                e + " run --config " + paper_only + " --input " + dir + "/in.wav --output " + dir + "/again.jsonl 2>&1",
                &out),
            0)
      << out;
  std::ifstream base(paper_only);
  const std::string text((std::istreambuf_iterator<char>(base)), std::istreambuf_iterator<char>());
  test::write_file(dir + "/seed2.conf", text + "\ntracker{ seed: 2 }\n");
  ASSERT_EQ(test::run_command(e + " run --config " + dir + "/seed2.conf --input " + dir + "/in.wav --output " + dir +
                                  "/seed2.jsonl 2>&1",
                              &out),
            0)
      << out;
  const std::string a = frame_lines(dir + "/out.jsonl"), b = frame_lines(dir + "/again.jsonl"),
                    c = frame_lines(dir + "/seed2.jsonl");
  ASSERT_GT(a.size(), 1000u);
  ASSERT_NE(a.find("\"id\":1"), std::string::npos);  // there are tracks to compare
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);  // the seed is used
}
