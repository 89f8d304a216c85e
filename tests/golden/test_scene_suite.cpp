// SPDX-License-Identifier: MIT
// `earshot eval --suite` (issue 6, docs/eval.md "Scene suite") through the real program on a small subset of
// scenes/suite/ (the full table is in docs/ACCURACY.md "Scene suite (issue 6)"): the command renders, runs and
// scores each scene for each array, prints one row per scene x array, and scores planar arrays by azimuth.
#include <gtest/gtest.h>

#include <string>

#include "support.hpp"

namespace earshot::test {
namespace {

using nlohmann::json;

TEST(SceneSuite, EvalSuiteRendersRunsAndScoresEachSceneForEachArray) {
  const std::string e = earshot_cmd(), suite = source_path("scenes/suite");
  std::string out;
  const std::string work = temp_dir("suite");
  ASSERT_EQ(run_command(e + " eval --json --suite " + suite + " --config " + source_path("configs/roman.conf") +
                            " --scene tts_rt05_snr20_talker --scene rt05_fan_only --work-dir " + work,
                        &out),
            0)
      << out;
  const json j = json::parse(out);
  ASSERT_EQ(j["rows"].size(), 2u) << out;
  const json& talker = j["rows"][0];
  const json& fan = j["rows"][1];
  EXPECT_EQ(talker["scene"], "tts_rt05_snr20_talker");
  EXPECT_EQ(fan["scene"], "rt05_fan_only");
  EXPECT_EQ(talker["array"], "roman");
  EXPECT_EQ(talker["mode"], "angle");  // roman's microphones are not in one plane
  EXPECT_EQ(talker["frames"], 240);    // 12 s, 50 ms hop
  EXPECT_NE(talker["conditions"].get<std::string>().find("RT60 0.5 s, SNR 20 dB, 1 talker (tts)"), std::string::npos)
      << talker["conditions"];
  // The espeak-ng talker is found: a loose sanity bound (the targets are in tests/golden/test_rooms.cpp).
  const json& est = talker["report"]["estimate"];
  ASSERT_TRUE(est["median_deg"].is_number());
  EXPECT_LT(est["median_deg"].get<double>(), 10.0);
  EXPECT_GT(talker["report"]["detection_rate"].get<double>(), 0.5);
  // No talker: nothing to score for the estimate, but the share of active frames is reported.
  EXPECT_EQ(fan["report"]["estimate"]["count"], 0);
  EXPECT_TRUE(fan["report"]["detection_rate"].is_null());
  EXPECT_TRUE(fan["active_fraction"].is_number());
  // --work-dir keeps every rendering, truth and run.
  for (const char* f : {"tts_rt05_snr20_talker.roman.wav", "tts_rt05_snr20_talker.roman.truth.json",
                        "rt05_fan_only.roman.jsonl"})
    EXPECT_TRUE(std::filesystem::exists(work + "/" + f)) << f;

  // The table: a header and one row per scene x array; a planar array is scored by azimuth.
  ASSERT_EQ(run_command(e + " eval --suite " + suite + " --config " + source_path("configs/circle6.conf") +
                            " --scene rt05_fan_only",
                        &out),
            0)
      << out;
  EXPECT_NE(out.find("est med"), std::string::npos) << out;
  EXPECT_NE(out.find("rt05_fan_only  circle6  azimuth"), std::string::npos) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 2) << out;

  // Bad use: an unknown scene is named with the suite's scenes; --suite without --config.
  EXPECT_EQ(run_command(e + " eval --suite " + suite + " --config " + source_path("configs/roman.conf") +
                            " --scene no_such_scene 2>&1",
                        &out),
            2);
  EXPECT_NE(out.find("--scene = no_such_scene: no such scene in the suite"), std::string::npos) << out;
  EXPECT_EQ(run_command(e + " eval --suite " + suite + " 2>&1", &out), 2);
  EXPECT_NE(out.find("--suite needs at least one --config"), std::string::npos) << out;
}

}  // namespace
}  // namespace earshot::test
