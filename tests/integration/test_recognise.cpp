// SPDX-License-Identifier: MIT
// A real recogniser as the judge of the separated streams (issue 17, section 2; docs/ACCURACY.md "Separated
// streams"): Debian's pocketsphinx (pocketsphinx_continuous, the en-us model, the command grammar of
// tests/separate_support.hpp) reads, for each talker of scenes where two talkers say different commands at once
// in a room (RT60 0.3-0.5 s): the dry espeak-ng voice, the talker's own reverberant image at microphone 1
// (earshot simulate --images), microphone 1 of the mix, and the talker's separated stream (earshot run
// --separate, 16 kHz). Also one talker next to a fan 5 dB below. Everything goes through the real program and
// files; pocketsphinx or espeak-ng missing is a failure naming the set-up command.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "recognise_support.hpp"

namespace earshot::test {
namespace {

double angle_between_deg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180.0 ? 360.0 - d : d;
}

struct tally {
  int right = 0, total = 0;
  double percent() const { return total > 0 ? 100.0 * right / total : 0.0; }
};

struct conditions {
  tally dry, image, mic, separated;
};

/// Renders the case, runs earshot with --separate, recognises each talker in the four conditions.
void judge(const std::string& dir, const room_case& c, conditions& out) {
  const std::string scene = dir + "/" + c.name + ".scene", mix = dir + "/" + c.name + ".wav",
                    truth = dir + "/" + c.name + ".json", images = dir + "/" + c.name + "_images",
                    run = dir + "/" + c.name + ".jsonl", sep = dir + "/" + c.name + "_sep";
  std::string text = room_scene(c);
  const std::string conf = source_path("configs/roman.conf");
  auto simulate = [&] {
    write_file(scene, text);
    ASSERT_EQ(run_command(earshot_cmd() + " simulate --config " + conf + " --scene " + scene + " --output " + mix +
                          " --truth " + truth + " --images " + images + " 2>&1"),
              0);
  };
  simulate();
  if (c.fan) {  // the fan 5 dB below the talker at the microphones
    const auto t = nlohmann::json::parse(read_text(truth));
    const double talker = t.at("sources").at(0).at("mic_level_db"),
                 fan = t.at("noise_sources").at(0).at("mic_level_db");
    const std::string from = "signal: fan role: noise level_db: -25";
    char to[64];
    std::snprintf(to, sizeof to, "signal: fan role: noise level_db: %.2f", -25.0 + (talker - 5.0 - fan));
    text.replace(text.find(from), from.size(), to);
    simulate();
  }
  ASSERT_EQ(run_command(earshot_cmd() + " run --config " + conf + " --input " + mix + " --output " + run +
                        " --separate " + sep + " --no-progress 2>&1"),
            0);
  // Each track's mean azimuth and frame count, from the run's output.
  std::map<std::int64_t, std::pair<double, int>> tracks;  // id -> (sum of unit vectors' angle via x,y), frames
  std::map<std::int64_t, std::pair<double, double>> xy;
  for (const auto& j : read_lines(run)) {
    if (j.value("type", "") != "frame") continue;
    for (const auto& t : j["tracks"]) {
      const auto id = t["id"].get<std::int64_t>();
      const double az = t["azimuth"].get<double>() * M_PI / 180.0;
      xy[id].first += std::cos(az);
      xy[id].second += std::sin(az);
      tracks[id].second += 1;
    }
  }
  const auto listing = nlohmann::json::parse(read_text(sep + "/tracks.json"));
  const auto t = nlohmann::json::parse(read_text(truth));
  for (std::size_t i = 0; i < c.talkers.size(); ++i) {
    const talker& who = c.talkers[i];
    const std::string want = normalise(who.text);
    const std::string base = dir + "/" + c.name + "_" + std::to_string(i + 1);
    ASSERT_EQ(run_command("espeak-ng -v " + who.voice + " -w '" + base + "_dry_raw.wav' '" + who.text + "' 2>&1"), 0);
    to_16k(base + "_dry_raw.wav", 1, base + "_dry.wav");
    to_16k(images + "/image_" + std::to_string(i + 1) + ".wav", 1, base + "_image.wav");
    to_16k(mix, 1, base + "_mic.wav");
    // The talker's track: the longest-lived one within 20 degrees of its direction.
    std::int64_t best = 0;
    int frames = 0;
    for (const auto& [id, sum] : xy) {
      const double az = std::atan2(sum.second, sum.first) * 180.0 / M_PI;
      if (angle_between_deg(az, who.azimuth_deg) < 20.0 && tracks[id].second > frames) {
        best = id;
        frames = tracks[id].second;
      }
    }
    std::string file;
    EXPECT_EQ(listing.at("sample_rate").get<int>(), 16000);
    for (const auto& e : listing.at("tracks"))
      if (e.at("id").get<std::int64_t>() == best) {
        file = sep + "/" + e.at("file").get<std::string>();
        // The stream starts before the talker's first sound (the pre-roll), and the file is there.
        EXPECT_LE(e.at("t0").get<double>(), t.at("sources").at(i).at("active").at(0).at(0).get<double>()) << file;
        EXPECT_TRUE(std::filesystem::exists(file)) << file;
      }
    EXPECT_FALSE(file.empty()) << c.name << " talker " << i + 1 << ": no track file near its direction";
    const std::string dry = recognise(dir, base + "_dry.wav"), image = recognise(dir, base + "_image.wav"),
                      mic = recognise(dir, base + "_mic.wav"), separated = file.empty() ? "" : recognise(dir, file);
    std::printf("%s talker %zu \"%s\" (track %lld): dry \"%s\", image \"%s\", mic \"%s\", separated \"%s\"\n",
                c.name.c_str(), i + 1, want.c_str(), static_cast<long long>(best), dry.c_str(), image.c_str(),
                mic.c_str(), separated.c_str());
    for (auto [cond, hyp] :
         {std::pair{&out.dry, dry}, {&out.image, image}, {&out.mic, mic}, {&out.separated, separated}}) {
      cond->total += 1;
      cond->right += hyp == want ? 1 : 0;
    }
  }
}

void print(const char* label, const conditions& r) {
  std::printf("%s: %% right over %d: dry %.0f, own reverberant image %.0f, one mic of the mix %.0f, separated %.0f\n",
              label, r.dry.total, r.dry.percent(), r.image.percent(), r.mic.percent(), r.separated.percent());
}

TEST(Recognise, TwoTalkersAtOnce) {
  require_tools();
  const std::string dir = temp_dir("recognise2");
  conditions r;
  for (const auto& c : two_talker_cases()) {
    judge(dir, c, r);
    if (HasFatalFailure()) return;
  }
  print("two talkers at once", r);
  EXPECT_GE(r.dry.percent(), 80.0) << "the recogniser itself";
  // Measured (docs/ACCURACY.md "Separated streams"): dry 83-92 %, image 50-58 %, one mic 0 %, separated 67 % with
  // the diffuse fit in the post-filter (twice, 2026-12-21; 50-58 % without it).
  EXPECT_GE(r.separated.percent(), r.mic.percent() + 30.0);
  EXPECT_GE(r.separated.percent(), r.image.percent() - 25.0);
  if (!HasFailure()) std::filesystem::remove_all(dir);
}

TEST(Recognise, TalkerNextToFan) {
  require_tools();
  const std::string dir = temp_dir("recognise_fan");
  conditions r;
  const std::vector<room_case> cases = {
      {"fan_rt04_a", 0.4, 41, {{"turn left", "en-us", 30, 1.5, 0.4}}, true},
      {"fan_rt05_b", 0.5, 42, {{"open the window", "en-gb+f3", -70, 1.5, 0.4}}, true},
      {"fan_rt03_c", 0.3, 43, {{"bring the cup", "en-us", 140, 1.5, 0.4}}, true},
      {"fan_rt04_d", 0.4, 44, {{"come here", "en-gb+f3", 0, 1.5, 0.4}}, true},
      {"fan_rt05_e", 0.5, 45, {{"look down", "en-us", -150, 1.5, 0.4}}, true},
  };
  for (const auto& c : cases) {
    judge(dir, c, r);
    if (HasFatalFailure()) return;
  }
  print("one talker, fan 5 dB below", r);
  // Measured: dry 80-100 %, image 40-60 %, one mic 0-20 %, separated 60 % with the diffuse fit (twice, 2026-12-21;
  // the image 40 % in both runs), 100 % without it (twice, the images 40-60 %), 40-80 % before the start level.
  EXPECT_GE(r.separated.percent(), r.mic.percent() + 10.0);
  EXPECT_GE(r.separated.percent(), r.image.percent() - 20.0);
  if (!HasFailure()) std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace earshot::test
