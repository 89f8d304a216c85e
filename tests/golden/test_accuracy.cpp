// SPDX-License-Identifier: MIT
// End to end through the real program (simulate -> run -> eval) on seeded free-field scenes: the accuracy
// targets of issue 2. Numbers are recorded in docs/ACCURACY.md. The white-noise scenes measure the paper's
// beamformer alone (filter.noise_reduction off): a source that plays white noise without a pause is what noise
// reduction (on by default) learns as stationary noise and removes after a second or two (docs/config.md
// "filter"). The speech-like scene and silence run on the defaults.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "support.hpp"

using namespace earshot;

namespace {
double num(const nlohmann::json& j) { return j.is_number() ? j.get<double>() : -1.0; }
void print(const char* what, const nlohmann::json& r) {
  std::printf("%s: peak median %.2f p90 %.2f within10 %.3f | estimate median %.2f | detection %.3f | false %.3f"
              " | right sphere %.3f (n=%d)\n",
              what, num(r["peak"]["median_deg"]), num(r["peak"]["p90_deg"]), num(r["peak"]["within_10_deg"]),
              num(r["estimate"]["median_deg"]), num(r["detection_rate"]), num(r["false_activity"]),
              num(r["peak"]["right_sphere"]), r["peak"]["count"].get<int>());
}
}  // namespace

TEST(accuracy, roman_white_noise_50_directions) {
  const auto dir = test::temp_dir("white50");
  const auto pos = test::random_directions(50, -40, 60, 1, 4, 2024);
  const auto r = test::simulate_run_eval(dir, test::config_with_noise_reduction(dir, "roman.conf", false),
                                         test::hopping_scene("white", pos, 0.6, 30, 11));
  print("white", r);
  EXPECT_GE(r["peak"]["count"].get<int>(), 400);
  EXPECT_LE(r["peak"]["median_deg"].get<double>(), 2.0);
  EXPECT_LE(r["peak"]["p90_deg"].get<double>(), 5.0);
  EXPECT_GE(r["detection_rate"].get<double>(), 0.95);
}

TEST(accuracy, roman_speech_50_directions) {
  const auto dir = test::temp_dir("speech50");
  const auto pos = test::random_directions(50, -40, 60, 1, 4, 77);
  const auto r = test::simulate_run_eval(dir, test::source_path("configs/roman.conf"),
                                         test::hopping_scene("speech", pos, 1.0, 30, 12));
  print("speech", r);
  EXPECT_GE(r["peak"]["count"].get<int>(), 300);
  EXPECT_LE(r["peak"]["median_deg"].get<double>(), 2.0);
  EXPECT_LE(r["peak"]["p90_deg"].get<double>(), 5.0);
  EXPECT_GE(r["detection_rate"].get<double>(), 0.8);
}

TEST(accuracy, roman_near_sources_find_their_sphere) {
  const auto dir = test::temp_dir("near");
  const auto pos = test::random_directions(40, -40, 60, 0.35, 0.95, 5);
  const auto r = test::simulate_run_eval(dir, test::config_with_noise_reduction(dir, "roman.conf", false),
                                         test::hopping_scene("white", pos, 0.6, 30, 13));
  print("near", r);
  EXPECT_GE(r["peak"]["right_sphere"].get<double>(), 0.8);
  EXPECT_LE(r["peak"]["median_deg"].get<double>(), 3.0);
}

TEST(accuracy, planar_circle_scored_by_azimuth) {
  const auto dir = test::temp_dir("circle");
  const auto pos = test::random_directions(30, -40, 60, 1, 4, 8);
  const auto r = test::simulate_run_eval(dir, test::config_with_noise_reduction(dir, "circle6.conf", false),
                                         test::hopping_scene("white", pos, 0.6, 30, 14), "--azimuth-only");
  print("circle6 (azimuth)", r);
  EXPECT_LE(r["peak"]["median_deg"].get<double>(), 3.0);
  EXPECT_LE(r["peak"]["p90_deg"].get<double>(), 8.0);
}

TEST(accuracy, tetrahedron_4_mics) {
  const auto dir = test::temp_dir("tetra");
  const auto pos = test::random_directions(30, -40, 60, 1, 4, 9);
  const auto r = test::simulate_run_eval(dir, test::config_with_noise_reduction(dir, "tetra4.conf", false),
                                         test::hopping_scene("white", pos, 0.6, 30, 15));
  print("tetra4", r);
  EXPECT_LE(r["peak"]["median_deg"].get<double>(), 4.0);
  EXPECT_LE(r["peak"]["p90_deg"].get<double>(), 8.0);
}

TEST(accuracy, silence_is_not_active) {
  const auto dir = test::temp_dir("silence");
  // A source that never starts: only sensor noise reaches the microphones.
  const std::string scene =
      "scene{ duration: 20 seed: 3 snr_db: 30\n source_1{ signal: white start_s: 19.99 stop_s: 20\n"
      " position_1{ x: 1 y: 0 z: 0 } } }\n";
  const auto r = test::simulate_run_eval(dir, test::source_path("configs/roman.conf"), scene);
  print("silence", r);
  ASSERT_GE(r["truth_silent_frames"].get<int>(), 300);
  EXPECT_LE(r["false_activity"].get<double>(), 0.05);
}

// Sensor noise alone, as a recording chain makes it (issue 14 item 3; docs/ACCURACY.md "Silence from start-up"):
// independent white noise per channel at -60 dBFS, each channel with its own DC offset (1-6 % of full scale, as
// uncalibrated ADCs have), a 50 Hz hum with odd harmonics on every channel alike, 10 dB below the noise, and an
// input that ends inside a window. Frames flagged active from the first second on: at most 1 %, on every array
// shape (their shipped configs, 48 and 16 kHz). Before the padded last frame faded its data out, the offsets' step
// to zero at the end of the input made that frame a "source" (1 of 70 frames, over 1 %, on 3 of these 6 arrays).
TEST(accuracy, sensor_noise_alone_is_silent_from_the_first_second_on_every_array) {
  const auto dir = test::temp_dir("sensor_noise");
  for (const char* name : {"paper_only.conf", "circle6.conf", "cube8.conf", "tetra4.conf", "arrays/respeaker_4mic.conf",
                           "arrays/minidsp_uma16.conf"}) {
    const settings s = test::config(name);
    const double fs = s.sample_rate_hz;
    const int nc = s.num_channels;
    const auto n = static_cast<std::size_t>(4.513 * fs);  // the issue measured 4.5 s from start-up
    std::mt19937 rng(17);
    std::normal_distribution<float> white(0.0f, 0.001f);  // -60 dBFS RMS
    std::vector<float> x(n * static_cast<std::size_t>(nc));
    for (std::size_t i = 0; i < n; ++i) {
      const double t = static_cast<double>(i) / fs;
      double hum = 0.0;
      for (int h = 1; h <= 7; h += 2) hum += std::sin(2.0 * std::numbers::pi * 50.0 * h * t) / h;
      for (int c = 0; c < nc; ++c)
        x[i * static_cast<std::size_t>(nc) + static_cast<std::size_t>(c)] =
            white(rng) + 0.01f * static_cast<float>(c % 6 + 1) * (c % 2 == 0 ? 1.0f : -1.0f) +
            static_cast<float>(0.001 / std::sqrt(10.0) * std::sqrt(2.0) * hum);
    }
    const std::string wav = dir + "/noise.wav", out = dir + "/out.jsonl";
    sim::write_audio(wav, x, nc, fs);
    std::string log;
    ASSERT_EQ(
        test::run_command(test::earshot_cmd() + " run --config " + test::source_path(std::string("configs/") + name) +
                              " --input " + wav + " --output " + out + " --no-progress 2>&1",
                          &log),
        0)
        << log;
    int frames = 0, active = 0, early = 0;
    bool padded = false;
    for (const auto& j : test::read_lines(out)) {
      if (j.value("type", "") != "frame") continue;
      padded = padded || j.value("padded", false);
      if (j["t"].get<double>() < 1.0) {
        early += j["active"].get<bool>();
        continue;
      }
      ++frames;
      active += j["active"].get<bool>();
    }
    std::printf("%s: active %d of %d frames from 1 s on (%d in the first second)\n", name, active, frames, early);
    ASSERT_TRUE(padded) << name << ": the input should end inside a window";
    ASSERT_GE(frames, 60) << name;
    EXPECT_LE(active, frames / 100) << name;
  }
}

// The estimate after a jump (issue 14 item 5; docs/ACCURACY.md "The estimate after a source moves"), scored from
// 0.3 s after each move instead of after the average's whole window, on the defaults and on two scenes that are
// not the demo's: the hopping speech-like source (roman.conf), and the held-apart espeak-ng talker beside a
// pink-noise source in a smaller room (cube8.conf). Before the restart looked for the new place in the window's own
// energies (an SNR gate instead): hopping speech within 10 degrees 0.955 (now 0.991), the held-apart scene p90
// 32.0 degrees (5.2 with it; 4.55 once the mean position was kept to the best point's own place).
TEST(accuracy, estimate_settles_within_0_3_s_of_a_jump) {
  const auto settled = [](const char* what, const std::string& config, const std::string& scene) {
    const auto r =
        test::simulate_run_eval(test::temp_dir(std::string("settle_") + config), test::source_path("configs/" + config),
                                test::read_text(test::source_path("scenes/" + scene)), "--estimate-settle 0.3");
    print(what, r);
    return r;
  };
  const auto hop = settled("hopping speech, settled 0.3 s", "roman.conf", "hopping_speech.scene");
  EXPECT_GE(hop["estimate"]["count"].get<int>(), 100);
  EXPECT_GE(hop["estimate"]["within_10_deg"].get<double>(), 0.98);
  EXPECT_LE(hop["estimate"]["p90_deg"].get<double>(), 2.0);
  EXPECT_GE(hop["detection_rate"].get<double>(), 0.9);
  const auto held =
      settled("held-apart talker and noise (cube8), settled 0.3 s", "cube8.conf", "hopping_tts_fan.scene");
  EXPECT_GE(held["estimate"]["count"].get<int>(), 80);
  // p90 4.55 and within 10 degrees 0.922 since the mean keeps to the best point's place (0.911 before); 3.80 and
  // 0.978 since the restart needs 3 active frames, not 4.
  EXPECT_LE(held["estimate"]["p90_deg"].get<double>(), 5.0);
  EXPECT_GE(held["estimate"]["within_10_deg"].get<double>(), 0.95);
  EXPECT_GE(held["detection_rate"].get<double>(), 0.45);
  // The same scene on roman (the scene the 3-frame restart was chosen on: 0.860 -> 0.925), and on cube8 a scene
  // held apart from both changes (scenes/held_apart/hopping_tts_office.scene: 0.892 -> 0.933, p90 20.1 -> 2.6).
  const auto roman = settled("talker and noise (roman), settled 0.3 s", "roman.conf", "hopping_tts_fan.scene");
  EXPECT_GE(roman["estimate"]["count"].get<int>(), 80);
  EXPECT_GE(roman["estimate"]["within_10_deg"].get<double>(), 0.9);
  EXPECT_GE(roman["detection_rate"].get<double>(), 0.45);
  const auto office = settled("held-apart office talker (cube8), settled 0.3 s", "cube8.conf",
                              "held_apart/hopping_tts_office.scene");
  EXPECT_GE(office["estimate"]["count"].get<int>(), 80);
  EXPECT_LE(office["estimate"]["p90_deg"].get<double>(), 5.0);
  EXPECT_GE(office["estimate"]["within_10_deg"].get<double>(), 0.9);
  EXPECT_GE(office["detection_rate"].get<double>(), 0.4);
}
