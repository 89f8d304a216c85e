// SPDX-License-Identifier: MIT
// The simulator's impulsive and spoken signals (issue 6, docs/scene.md "Signals"): the door slam's envelope,
// spectrum, level and truth; speech from espeak-ng (signal: tts) and its errors (espeak-ng missing, failing).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "earshot/core/error.hpp"
#include "earshot/dsp/fft.hpp"
#include "earshot/sim/scene.hpp"

namespace {

using namespace earshot;
using namespace earshot::sim;

constexpr double fs = 48000.0;

settings one_mic() {
  settings s;
  s.num_channels = 1;
  s.mic_positions_m = {{0.0, 0.0, 0.0}};
  s.origin_is_centroid = false;
  s.sample_rate_hz = fs;
  s.speed_of_sound_m_s = 343.0;
  return s;
}

std::string write_scene(const std::string& name, const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / ("earshot-sounds-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

std::string all_messages(const input_error& e) {
  std::string s;
  for (const auto& p : e.problems()) s += p.to_string() + "\n";
  return s;
}

TEST(sim_sounds, slam_decays_60_db_in_decay_s_and_starts_within_a_few_ms) {
  for (const double decay : {0.05, 0.08, 0.1}) {
    const std::vector<float> x = slam_burst(static_cast<std::size_t>(fs), fs, decay, 5);
    // Energy in 2 ms windows, in dB relative to the loudest window.
    const std::size_t w = static_cast<std::size_t>(0.002 * fs);
    std::vector<double> db;
    for (std::size_t n = 0; n + w <= x.size(); n += w) {
      double e = 0;
      for (std::size_t i = n; i < n + w; ++i) e += static_cast<double>(x[i]) * x[i];
      db.push_back(10.0 * std::log10(e + 1e-300));
    }
    const auto loudest = std::max_element(db.begin(), db.end());
    const double top = *loudest;
    // An impact: the first 10 ms hold more energy than any later 10 ms (2 ms windows fluctuate by a few dB).
    const std::size_t ten = static_cast<std::size_t>(0.01 * fs);
    std::vector<double> coarse;
    for (std::size_t n = 0; n + ten <= x.size(); n += ten) {
      double e = 0;
      for (std::size_t i = n; i < n + ten; ++i) e += static_cast<double>(x[i]) * x[i];
      coarse.push_back(e);
    }
    EXPECT_EQ(std::max_element(coarse.begin(), coarse.end()) - coarse.begin(), 0) << decay;
    // Least-squares slope of the windows between -10 and -50 dB: the decay rate.
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    int count = 0;
    for (std::size_t i = static_cast<std::size_t>(loudest - db.begin()); i < db.size(); ++i) {
      const double v = db[i] - top;
      if (v > -10.0 || v < -50.0) continue;
      const double t = static_cast<double>(i) * 0.002;
      sx += t;
      sy += v;
      sxx += t * t;
      sxy += t * v;
      ++count;
    }
    ASSERT_GT(count, 5) << decay;
    const double slope = (count * sxy - sx * sy) / (count * sxx - sx * sx);  // dB per s
    EXPECT_NEAR(-60.0 / slope, decay, 0.1 * decay) << decay;
    // Exactly zero once the envelope is 80 dB down; unit RMS over the active part.
    const auto end = static_cast<std::size_t>(std::ceil((0.001 + decay * 80.0 / 60.0) * fs)) + 1;
    EXPECT_TRUE(std::all_of(x.begin() + static_cast<std::ptrdiff_t>(end), x.end(), [](float v) { return v == 0.0f; }));
    const auto active = static_cast<std::size_t>(slam_active_s(decay) * fs);
    double e = 0;
    for (std::size_t n = 0; n < active; ++n) e += static_cast<double>(x[n]) * x[n];
    EXPECT_NEAR(std::sqrt(e / static_cast<double>(active)), 1.0, 0.01) << decay;
  }
}

TEST(sim_sounds, slam_is_broadband) {
  const std::size_t n = 8192;
  const std::vector<float> x = slam_burst(n, fs, 0.08, 9);
  real_fft fft(n, 1);
  std::copy(x.begin(), x.end(), fft.input());
  fft.execute();
  double total = 0, above_2k = 0, above_4k = 0, band = 0;
  for (std::size_t k = 1; k <= n / 2; ++k) {
    const double f = static_cast<double>(k) * fs / static_cast<double>(n);
    const double p = std::norm(fft.output()[k]);
    total += p;
    if (f >= 2000) above_2k += p;
    if (f >= 4000) above_4k += p;
    if (f >= 100 && f <= 8000) band += p;
  }
  // A slam is heard (and localized) over the whole speech band, not only as a thump.
  EXPECT_GT(above_2k / total, 0.1);
  EXPECT_GT(above_4k / total, 0.05);
  EXPECT_GT(band / total, 0.5);
  EXPECT_LT(above_2k / total, 0.8);  // tilted towards low frequencies, as a panel's impact is
}

TEST(sim_sounds, slam_in_a_scene_has_its_truth_interval_and_arrives_on_time) {
  scene sc;
  sc.duration_s = 2.0;
  sc.snr_db = INFINITY;
  source_spec src;
  src.signal = signal_kind::slam;
  src.decay_s = 0.06;
  src.start_s = 0.7;
  src.positions = {{0.0, {1.5, 0.0, 0.0}}};
  sc.sources = {src};
  const rendering r = render(sc, one_mic());
  const auto& active = r.truth["sources"][0]["active"];
  ASSERT_EQ(active.size(), 1u);
  EXPECT_NEAR(active[0][0].get<double>(), 0.7, 1e-6);
  EXPECT_NEAR(active[0][1].get<double>(), 0.7 + slam_active_s(0.06), 1e-6);
  EXPECT_EQ(r.truth["sources"][0]["signal"], "slam");
  // The first sample above -60 dB of the peak arrives 1.5 m / c after start_s (within the 1 ms attack).
  float peak = 0;
  for (float v : r.interleaved) peak = std::max(peak, std::abs(v));
  std::size_t first = 0;
  while (first < r.interleaved.size() && std::abs(r.interleaved[first]) < 1e-3f * peak) ++first;
  EXPECT_NEAR(static_cast<double>(first) / fs, 0.7 + 1.5 / 343.0, 0.0015);
}

TEST(sim_sounds, slam_and_tts_keys_are_read_and_checked) {
  const std::string good = write_scene("good.scene", R"(scene{
  duration: 3
  source_1{ signal: slam decay_s: 0.05 start_s: 1 position_1{ azimuth: 30 distance: 2 } }
  source_2{ signal: tts text: "Hello there." voice: en-gb+f3 words_per_minute: 140 position_1{ azimuth: -30 distance: 2 } }
}
)");
  const scene sc = load_scene(good);
  ASSERT_EQ(sc.sources.size(), 2u);
  EXPECT_EQ(sc.sources[0].signal, signal_kind::slam);
  EXPECT_DOUBLE_EQ(sc.sources[0].decay_s, 0.05);
  EXPECT_EQ(sc.sources[1].signal, signal_kind::tts);
  EXPECT_EQ(sc.sources[1].text, "Hello there.");
  EXPECT_EQ(sc.sources[1].voice, "en-gb+f3");
  EXPECT_DOUBLE_EQ(sc.sources[1].words_per_minute, 140.0);
  EXPECT_EQ(sc.sources[1].line, 4);  // the text: key, for errors at render time

  const std::string bad = write_scene("bad.scene", R"(scene{
  source_1{ signal: slam decay_s: 3 position_1{ azimuth: 30 distance: 2 } }
  source_2{ signal: tts position_1{ azimuth: -30 distance: 2 } }
  source_3{ signal: tts text: "Hi." voice: "en us" position_1{ azimuth: 0 distance: 2 } }
  source_4{ signal: slm position_1{ azimuth: 0 distance: 2 } }
}
)");
  try {
    load_scene(bad);
    FAIL() << "expected input_error";
  } catch (const input_error& e) {
    const std::string m = all_messages(e);
    EXPECT_NE(m.find("bad.scene:2:"), std::string::npos) << m;
    EXPECT_NE(m.find("scene.source_1.decay_s = 3: out of range"), std::string::npos) << m;
    EXPECT_NE(m.find("scene.source_2.text: missing; signal: tts needs text"), std::string::npos) << m;
    EXPECT_NE(m.find("scene.source_3.voice = en us: not a voice name"), std::string::npos) << m;
    EXPECT_NE(m.find("did you mean 'slam'?"), std::string::npos) << m;
  }
}

TEST(sim_sounds, tts_renders_espeak_ng_speech_with_pauses) {
  const std::string path = write_scene("tts.scene", R"(scene{
  duration: 4
  snr_db: off
  source_1{ signal: tts text: "Good morning. Please close the door." position_1{ azimuth: 0 distance: 1 } }
}
)");
  const rendering r = render(load_scene(path), one_mic());
  const auto& active = r.truth["sources"][0]["active"];
  ASSERT_GE(active.size(), 2u) << active.dump();  // a pause at the full stop at least
  const double first = active[0][0].get<double>(), last = active[active.size() - 1][1].get<double>();
  EXPECT_LT(first, 0.5);
  EXPECT_GT(last - first, 1.0);  // two short sentences last well over a second
  EXPECT_LT(last, 4.0);
  // Unit RMS at 1 m over its active parts (1 / r at 1 m, direct path only).
  double e = 0;
  std::size_t count = 0;
  for (const auto& iv : active) {
    for (auto n = static_cast<std::size_t>(iv[0].get<double>() * fs);
         n < std::min(r.interleaved.size(), static_cast<std::size_t>(iv[1].get<double>() * fs)); ++n) {
      e += static_cast<double>(r.interleaved[n]) * r.interleaved[n];
      ++count;
    }
  }
  ASSERT_GT(count, 0u);
  EXPECT_NEAR(std::sqrt(e / static_cast<double>(count)), 1.0, 0.05);
  // The same scene renders the same samples (espeak-ng is deterministic).
  const rendering again = render(load_scene(path), one_mic());
  EXPECT_EQ(again.interleaved, r.interleaved);
}

TEST(sim_sounds, tts_errors_name_the_scene_line_when_espeak_ng_is_missing_or_fails) {
  const std::string path = write_scene("tts_err.scene", R"(scene{
  duration: 2
  source_1{ signal: tts
            text: "Hello." voice: xx-nonexistent position_1{ azimuth: 0 distance: 1 } }
}
)");
  const scene sc = load_scene(path);
  try {
    render(sc, one_mic());
    FAIL() << "expected input_error for an unknown voice";
  } catch (const input_error& e) {
    const std::string m = all_messages(e);
    EXPECT_NE(m.find("tts_err.scene:4:13: scene.source_1.text = Hello.: espeak-ng failed"), std::string::npos) << m;
  }
  const char* old_path = std::getenv("PATH");
  const std::string saved = old_path ? old_path : "";
  ::setenv("PATH", "/nonexistent-earshot-test", 1);
  scene ok = sc;
  ok.sources[0].voice = "en";
  try {
    render(ok, one_mic());
    ::setenv("PATH", saved.c_str(), 1);
    FAIL() << "expected input_error without espeak-ng on PATH";
  } catch (const input_error& e) {
    ::setenv("PATH", saved.c_str(), 1);
    const std::string m = all_messages(e);
    EXPECT_NE(m.find("tts_err.scene:4:13:"), std::string::npos) << m;
    EXPECT_NE(m.find("cannot run espeak-ng"), std::string::npos) << m;
  }
}

}  // namespace
