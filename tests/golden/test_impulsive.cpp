// SPDX-License-Identifier: MIT
// A single impulsive sound in a reverberant room (issue 6, "door slam"): scenes/door_slam.scene (three slams from
// different directions, RT60 0.5 s) through the real program (simulate -> run). Checked, against the issue's
// physical targets (docs/ACCURACY.md "Door slam"):
// - the frames that hold a slam point at it within 10 degrees: `peak`, `refined` and `estimate` (the estimate is
//   defined on them: every slam comes after the first n frames). A frame holds the slam when the analysis
//   window's Hann weight at the slam's arrival at the array is at least 0.3; the burst's energy lies in its first
//   ~10 ms, so in a frame where the onset falls on the window's low-weight edge the room's reflections, which
//   arrive over the next 85 ms at full weight, outweigh the direct sound. With a 50 ms hop and 85 ms frames, every
//   arrival is within 25 ms of a frame centre (weight >= 0.37), so each slam has one or two such frames.
// - precedence (issue 14 item 2): every frame in the 0.25 s after a slam's arrival reports its direction within
//   5 degrees, the reflections of the decay notwithstanding;
// - it leaves no lasting track: no track is reported 1 s or more after a slam's arrival (tracker.remove_after_s
//   is 0.4 s), up to the next slam; and its tail starts none: every track is first reported within 15 degrees of
//   a slam.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "support.hpp"

namespace earshot::test {
namespace {

using nlohmann::json;

std::vector<json> frame_lines(const std::string& path, json& end_line) {
  std::ifstream in(path);
  std::vector<json> out;
  std::string line;
  while (std::getline(in, line)) {
    json j = json::parse(line);
    const std::string type = j.value("type", "");
    if (type == "end") end_line = j;
    if (type == "frame") out.push_back(std::move(j));
  }
  return out;
}

vec3 point_of(const json& p) { return {p["x"].get<double>(), p["y"].get<double>(), p["z"].get<double>()}; }

TEST(Impulsive, DoorSlamIsLocalizedAndLeavesNoLastingTrack) {
  const std::string dir = temp_dir("slam");
  const std::string e = earshot_cmd(), conf = source_path("configs/roman.conf");
  std::string out;
  ASSERT_EQ(run_command(e + " simulate --config " + conf + " --scene " + source_path("scenes/door_slam.scene") +
                            " --output " + dir + "/slam.wav --truth " + dir + "/truth.json 2>&1",
                        &out),
            0)
      << out;
  ASSERT_EQ(run_command(e + " run --no-progress --config " + conf + " --input " + dir + "/slam.wav --output " + dir +
                            "/out.jsonl 2>&1",
                        &out),
            0)
      << out;
  json truth;
  {
    std::ifstream t(dir + "/truth.json");
    truth = json::parse(t);
  }
  json end_line;
  const std::vector<json> frames = frame_lines(dir + "/out.jsonl", end_line);
  ASSERT_FALSE(frames.empty());
  const double frame_s = end_line.at("frame_s").get<double>();
  const double c = truth.at("speed_of_sound").get<double>();
  ASSERT_NEAR(truth.at("room").at("rt60").get<double>(), 0.5, 0.05);

  const auto& sources = truth.at("sources");
  ASSERT_EQ(sources.size(), 3u);
  std::set<long long> lasting;
  for (std::size_t k = 0; k < sources.size(); ++k) {
    const auto& src = sources[k];
    ASSERT_EQ(src.at("signal").get<std::string>(), "slam");
    const vec3 at = point_of(src.at("positions")[0]);
    const double arrival = src.at("start").get<double>() + norm(at) / c;
    const double next = k + 1 < sources.size() ? sources[k + 1].at("start").get<double>() : 1e9;
    int held = 0, after = 0;
    for (const auto& f : frames) {
      const double t = f.at("t").get<double>();
      const double d = arrival - t;
      // Hann weight of the window centred on t at the arrival.
      const double w = std::abs(d) < frame_s / 2 ? std::pow(std::cos(std::numbers::pi * d / frame_s), 2) : 0.0;
      if (w >= 0.3) {
        ++held;
        const double peak_err = angle_between_deg(point_of(f.at("peak")), at);
        const double refined_err = angle_between_deg(point_of(f.at("refined")), at);
        std::printf(
            "slam %zu: frame t %.3f (window weight at the onset %.2f): active %d, peak %.2f deg, refined "
            "%.2f deg",
            k + 1, t, w, f.at("active").get<bool>() ? 1 : 0, peak_err, refined_err);
        EXPECT_TRUE(f.at("active").get<bool>()) << "slam " << k + 1 << " t " << t;
        EXPECT_LE(peak_err, 10.0) << "slam " << k + 1 << " t " << t;
        EXPECT_LE(refined_err, 10.0) << "slam " << k + 1 << " t " << t;
        // The estimate is defined here (the slams come after the run's first n frames).
        ASSERT_FALSE(f.at("estimate").is_null()) << "slam " << k + 1 << " t " << t;
        const double estimate_err = angle_between_deg(point_of(f.at("estimate")), at);
        std::printf(", estimate %.2f deg\n", estimate_err);
        EXPECT_LE(estimate_err, 10.0) << "slam " << k + 1 << " t " << t;
      }
      // Precedence (issue 14 item 2): every frame whose window centre lies in the 0.25 s after the arrival
      // reports the slam's direction within 5 degrees (detect/precedence.hpp), though the room's reflections
      // outweigh the decaying direct sound in them (measured without the hold: 5 of 19 such frames within 5).
      if (t >= arrival && t <= arrival + 0.25) {
        const double err = angle_between_deg(point_of(f.at("refined")), at);
        std::printf("slam %zu: frame t %.3f, %.3f s after the arrival: refined %.2f deg, peak %.2f deg\n", k + 1, t,
                    t - arrival, err, angle_between_deg(point_of(f.at("peak")), at));
        EXPECT_LE(err, 5.0) << "slam " << k + 1 << " t " << t;
        EXPECT_LE(angle_between_deg(point_of(f.at("peak")), at), 5.0) << "slam " << k + 1 << " t " << t;
        ++after;
      }
      if (t >= arrival + 1.0 && t < next)
        for (const auto& tr : f.value("tracks", json::array())) lasting.insert(tr.at("id").get<long long>());
    }
    EXPECT_GE(held, 1) << "slam " << k + 1;
    EXPECT_GE(after, 4) << "slam " << k + 1;  // 0.25 s of 50 ms hops
    EXPECT_LE(held, 2) << "slam " << k + 1;
  }
  std::set<long long> ids;
  for (const auto& f : frames)
    for (const auto& tr : f.value("tracks", json::array())) {
      if (!ids.insert(tr.at("id").get<long long>()).second) continue;
      // The tail starts no track (issue 14 item 2): where a track is first reported, it is at a slam. Before the
      // hold kept reflections from starting tracks, the third slam's tail started one at a wall image 69
      // degrees from the nearest slam.
      double nearest = 180.0;
      for (const auto& src : sources)
        nearest = std::min(nearest, angle_between_deg(point_of(tr), point_of(src.at("positions")[0])));
      std::printf("track %lld first reported at t %.3f, %.1f deg from the nearest slam\n", tr.at("id").get<long long>(),
                  f.at("t").get<double>(), nearest);
      EXPECT_LE(nearest, 15.0) << "track " << tr.at("id").get<long long>() << " started by a reflection";
    }
  std::printf("door slams: %zu track ids in the run, %zu alive 1 s or more after a slam\n", ids.size(), lasting.size());
  EXPECT_TRUE(lasting.empty()) << lasting.size() << " tracks alive 1 s after a slam";
}

}  // namespace
}  // namespace earshot::test
