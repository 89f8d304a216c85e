// SPDX-License-Identifier: MIT
// The speech probability in the whole pipeline with the simulator (issue 17 section 1): a talker and a fan, a
// talker and music, at once in a room of the held-apart `eval` set (tests/tools/speech_data.hpp): the talker's
// track speech >= 0.8, the other's <= 0.2 (mean over the track's life). Needs espeak-ng (scripts/setup.sh full).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "support.hpp"
#include "tools/speech_data.hpp"

using namespace earshot;
namespace sd = earshot::speech_data;

namespace {
std::string tmp_dir() {
  const std::string d =
      std::filesystem::temp_directory_path().string() + "/earshot_speech_g_" + std::to_string(::getpid());
  std::filesystem::create_directories(d);
  return d;
}
}  // namespace

namespace {
/// A talker and another source at once (same level, 90 degrees apart, both starting after 1 s of quiet) in the
/// eval set's first room: the mean speech of the track nearest each source (within 25 degrees).
std::pair<double, double> talker_and(sd::kind other) {
  const settings s = test::config("roman.conf");
  const std::string tmp = tmp_dir();
  const double fs = s.sample_rate_hz;
  std::vector<sd::example> ex = sd::examples(sd::set::eval, 1, 1, 6.0, fs, tmp);
  const sd::example& talker = ex[0];
  const sd::example& noise = ex[static_cast<std::size_t>(other)];
  sim::scene sc = sd::scene_for(talker, sd::set::eval, 1, fs, tmp, 25.0);
  sc.sources[0].positions[0].position_m = {1.4, 0.2, 0.1};
  sim::source_spec b = sc.sources[0];
  b.id = 2;
  b.file = tmp + "/other.wav";
  sim::write_audio(b.file, noise.signal, 1, fs);
  b.positions[0].position_m = {-0.2, 1.4, 0.0};
  sc.sources.push_back(b);
  // Both start after 1 s of quiet (the pipeline's first frames have no history to fill a new track's window).
  sc.duration_s += 1.0;
  for (sim::source_spec& src : sc.sources) src.start_s = 1.0;
  const std::vector<frame_result> rs = sd::run_pipeline(sim::render(sc, s), s);
  std::filesystem::remove_all(tmp);
  if (std::getenv("SPEECH_TRACE"))
    for (const frame_result& r : rs)
      for (int i = 0; i < r.tracks.count; ++i)
        std::printf("t %.2f track %lld speech %.2f\n", r.t_s,
                    static_cast<long long>(r.tracks.items[static_cast<std::size_t>(i)].id),
                    r.tracks.items[static_cast<std::size_t>(i)].speech);
  double best_a = 180, best_b = 180, speech_a = -1, speech_b = -1;
  for (const auto& [id, life] : sd::lives(rs)) {
    if (life.frames < 10) continue;
    const double da = sd::angle_deg(life.dir_sum, sc.sources[0].positions[0].position_m);
    const double db = sd::angle_deg(life.dir_sum, b.positions[0].position_m);
    std::printf("track %lld: %d frames, %.1f deg from the talker, %.1f from the %s, mean speech %.3f\n",
                static_cast<long long>(id), life.frames, da, db, sd::name(other), life.mean());
    if (da < 25 && da < best_a) best_a = da, speech_a = life.mean();
    if (db < 25 && db < best_b) best_b = db, speech_b = life.mean();
  }
  return {speech_a, speech_b};
}

// The talker's track is speech, the other source's is not (both tracked).
void expect_talker_apart_from(sd::kind other) {
  const auto [talker, rest] = talker_and(other);
  ASSERT_GE(talker, 0.0) << "no track at the talker";
  ASSERT_GE(rest, 0.0) << "no track at the " << sd::name(other);
  EXPECT_GE(talker, 0.8);
  EXPECT_LE(rest, 0.2);
}
}  // namespace

TEST(SpeechScene, TalkerNextToAFan) { expect_talker_apart_from(sd::kind::fan); }

TEST(SpeechScene, TalkerNextToMusic) { expect_talker_apart_from(sd::kind::music); }
