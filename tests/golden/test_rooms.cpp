// SPDX-License-Identifier: MIT
// Rooms (issue 6): reverberant scenes of scenes/suite/ rendered, run and scored through the real program.
// Bounds are the measured values with a margin (docs/ACCURACY.md "Rooms"); where the target is not met
// yet the test guards the measured level and says so.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "support.hpp"

namespace earshot::test {
namespace {

/// Fraction of frames marked active in a run's output.
double active_fraction(const std::string& jsonl) {
  std::ifstream f(jsonl);
  std::string line;
  int frames = 0, active = 0;
  while (std::getline(f, line)) {
    const auto j = nlohmann::json::parse(line);
    if (j.value("type", "") != "frame") continue;
    ++frames;
    active += j.value("active", false) ? 1 : 0;
  }
  return frames > 0 ? static_cast<double>(active) / frames : 0.0;
}

nlohmann::json suite_eval(const std::string& dir, const std::string& config, const std::string& scene) {
  return simulate_run_eval(dir, config, read_text(source_path("scenes/suite/" + scene)));
}

/// The golden talker scene with its position (azimuth 40, elevation 10, 2 m) replaced.
std::string talker_scene_at(const std::string& position) {
  std::string scene = read_text(source_path("scenes/suite/rt05_snr20_talker.scene"));
  const std::string original = "azimuth: 40 elevation: 10 distance: 2 }";
  const auto at = scene.find(original);
  EXPECT_NE(at, std::string::npos);
  if (at != std::string::npos) scene.replace(at, original.size(), position + " }");
  return scene;
}

/// The first target: RT60 0.5 s, SNR 20 dB, one talker 1, 2 and 3 m away, roman6: median direction error
/// of `estimate` <= 2 deg and a share of active frames within 10 deg of at least `share` (the estimate is null for
/// the first n frames). At 3 m the talker stands 0.24 m from a wall, beyond the room's critical distance (about
/// 0.8 m): the hardest of the 3 m places (1.8-1.9 deg measured; docs/ACCURACY.md "Rooms").
void talker_at_1_2_3_m(const std::string& dir, bool noise_reduction, double share) {
  for (const char* distance : {"1", "2", "3"}) {
    const std::string scene = talker_scene_at(std::string("azimuth: 40 elevation: 10 distance: ") + distance);
    const auto r = simulate_run_eval(dir, config_with_noise_reduction(dir, "roman.conf", noise_reduction), scene);
    const auto& e = r["estimate"];
    std::printf("rt05 snr20 talker %s m roman6, noise reduction %s: estimate median %.2f deg, within 10 deg %.3f\n",
                distance, noise_reduction ? "on" : "off", e["median_deg"].get<double>(),
                e["within_10_deg"].get<double>());
    EXPECT_LE(e["median_deg"].get<double>(), 2.0) << distance;
    EXPECT_GE(e["within_10_deg"].get<double>(), share) << distance;
  }
}

TEST(Rooms, TalkerRt05Snr20Roman6) {
  // Noise reduction off: measured 0.44 / 0.31 / 1.83 deg; within 10 deg 100 / 100 / 98.7 %.
  talker_at_1_2_3_m(temp_dir("rooms-talker"), false, 0.95);
}

TEST(Rooms, FanAloneIsNotASourceWithNoiseReduction) {
  const std::string dir = temp_dir("rooms-fan");
  const std::string e = earshot_cmd();
  write_file(dir + "/fan.scene", read_text(source_path("scenes/suite/rt05_fan_only.scene")));
  const std::string plain = config_with_noise_reduction(dir, "roman.conf", false);
  const std::string nr = config_with_noise_reduction(dir, "roman.conf", true);
  ASSERT_EQ(run_command(e + " simulate --config " + plain + " --scene " + dir + "/fan.scene --output " + dir +
                        "/fan.wav --truth " + dir + "/t.json 2>&1"),
            0);
  for (const bool on : {false, true}) {
    const std::string out = dir + (on ? "/nr.jsonl" : "/plain.jsonl");
    ASSERT_EQ(run_command(e + " run --config " + (on ? nr : plain) + " --input " + dir + "/fan.wav --output " + out),
              0);
    const double a = active_fraction(out);
    std::printf("fan alone (rt05): noise reduction %s: %.1f %% of frames active\n", on ? "on" : "off", 100.0 * a);
    if (on) {
      EXPECT_LE(a, 0.10);
    } else {
      EXPECT_GE(a, 0.5);  // without noise reduction the fan is a confident source (measured 100 %)
    }
  }
}

TEST(Rooms, TalkerRt05Snr20Roman6WithNoiseReduction) {
  // Target 1 with filter.noise_reduction on (the default: SNR weight with the precedence form of the reverberation
  // estimate, noise cross-spectrum subtraction). Measured 1 / 2 / 3 m: median 0.50 / 0.26 / 1.89 deg, within
  // 10 deg 0.993 / 0.966 / 0.986.
  talker_at_1_2_3_m(temp_dir("rooms-talker-nr"), true, 0.95);
}

TEST(Rooms, TalkerAt3mFromOtherPlacesInTheRoom) {
  // Target 1 at 3 m from three more places in the same room (each 0.6 m or more from every wall), so that the
  // target is not met at one place only. Measured median 0.92 / 1.77 / 0.64 deg.
  const std::string dir = temp_dir("rooms-talker-3m");
  for (const char* azimuth : {"-30", "0", "20"}) {
    const auto r =
        simulate_run_eval(dir, config_with_noise_reduction(dir, "roman.conf", true),
                          talker_scene_at(std::string("azimuth: ") + azimuth + " elevation: 10 distance: 3"));
    const auto& e = r["estimate"];
    std::printf("rt05 snr20 talker 3 m at azimuth %s: estimate median %.2f deg, within 10 deg %.3f\n", azimuth,
                e["median_deg"].get<double>(), e["within_10_deg"].get<double>());
    EXPECT_LE(e["median_deg"].get<double>(), 2.0) << azimuth;
    EXPECT_GE(e["within_10_deg"].get<double>(), 0.9) << azimuth;
  }
}

/// The talker's share of its scored frames with the estimate within 10 deg, with a fan `scene` at some level.
double talker_wins(const std::string& dir, bool noise_reduction, const std::string& scene) {
  const auto r = suite_eval(dir, config_with_noise_reduction(dir, "roman.conf", noise_reduction), scene);
  const double w = r["estimate"]["within_10_deg"].get<double>();
  std::printf("%s, noise reduction %s: estimate within 10 deg of the talker %.3f, median %.1f deg, detection %.3f\n",
              scene.c_str(), noise_reduction ? "on" : "off", w, r["estimate"]["median_deg"].get<double>(),
              r["detection_rate"].get<double>());
  return w;
}

TEST(Rooms, TalkerWinsOverAFanWithNoiseReduction) {
  // Target 2: a fan 6 dB (rt05_fan6_talker: 7 dB at the mics) and 2 dB below the talker. Without noise reduction
  // plain PHAT loses almost every frame to the fan; with it the fan's cross-spectrum is removed. Measured
  // 0.957 (6 dB) and 0.923 (2 dB); the target is 0.8 for both.
  const std::string dir = temp_dir("rooms-fan-talker");
  EXPECT_GE(talker_wins(dir, true, "rt05_fan6_talker.scene"), 0.8);
  EXPECT_GE(talker_wins(dir, true, "rt05_fan2_talker.scene"), 0.8);
  // Without noise reduction the fan wins: measured 0.012 with the band to 8 kHz, 0.131 with it to 16 kHz (the
  // talker's fricatives above 8 kHz, where the fan is weak, take some frames back), 0.2625 since the average
  // restarts its window on a jump (the talker's strong onsets now take the estimate back for a while), 0.4125
  // since the restart needs 3 active frames, not 4 (2026-12-25: the estimate follows a talker sooner, with or
  // without noise reduction). The bound says what the control is for: the fan still wins most frames without
  // noise reduction (the talker under half), against 0.957 with it.
  EXPECT_LT(talker_wins(dir, false, "rt05_fan6_talker.scene"), 0.5);
}

}  // namespace
}  // namespace earshot::test
