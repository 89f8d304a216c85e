// SPDX-License-Identifier: MIT
// The speech probability (speech/speech.hpp, docs/speech.md) on the `eval` set of tests/tools/speech_data.hpp:
// texts, voices, seeds, rooms and positions the classifier was not fitted on. Needs espeak-ng (scripts/setup.sh
// full): without it the tests fail naming the command.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <map>

#include "earshot/pipeline/pipeline.hpp"
#include "support.hpp"
#include "tools/speech_data.hpp"

using namespace earshot;
namespace sd = earshot::speech_data;

namespace {

std::string tmp_dir() {
  const std::string d =
      std::filesystem::temp_directory_path().string() + "/earshot_speech_" + std::to_string(::getpid());
  std::filesystem::create_directories(d);
  return d;
}

/// Every frame's pipeline result for a rendering.
std::vector<frame_result> run_pipeline(const sim::rendering& r, const settings& s) {
  pipeline p(s);
  std::vector<frame_result> out;
  audio_frame fr(r.num_channels, s.frame_samples);
  const std::size_t frames = r.interleaved.size() / static_cast<std::size_t>(r.num_channels);
  std::int64_t index = 0;
  for (std::size_t start = 0; start + static_cast<std::size_t>(s.frame_samples) <= frames;
       start += static_cast<std::size_t>(s.hop_samples)) {
    for (int c = 0; c < r.num_channels; ++c)
      for (int i = 0; i < s.frame_samples; ++i)
        fr.channel(c)[i] = r.interleaved[(start + static_cast<std::size_t>(i)) * r.num_channels + c];
    fr.index = index++;
    fr.first_sample = static_cast<std::int64_t>(start);
    frame_result res;
    p.process(fr, res);
    out.push_back(res);
  }
  return out;
}

/// Mean speech over each track id's life, with its mean direction's angle to `target`.
struct track_life {
  double speech_sum = 0;
  int frames = 0;
  vec3 dir_sum;
  double mean() const { return frames ? speech_sum / frames : 0; }
};
std::map<std::int64_t, track_life> lives(const std::vector<frame_result>& rs) {
  std::map<std::int64_t, track_life> m;
  for (const frame_result& r : rs)
    for (int i = 0; i < r.tracks.count; ++i) {
      const track& t = r.tracks.items[static_cast<std::size_t>(i)];
      track_life& l = m[t.id];
      l.speech_sum += t.speech;
      ++l.frames;
      l.dir_sum = l.dir_sum + t.position.position * (1.0 / std::max(1e-9, t.position.distance_m));
    }
  return m;
}
double angle_deg(vec3 a, vec3 b) {
  const double c = dot(a, b) / std::max(1e-12, norm(a) * norm(b));
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / std::numbers::pi;
}

}  // namespace

TEST(Speech, SteeringFindsTheSourcePower) {
  const settings s = test::config("roman.conf");
  const vec3 src{1.5, 0.8, 0.3};
  const audio_frame f = test::point_source_frame(s, src, 3, 60.0);
  stft tr(s.num_channels, s.frame_samples);
  spectra sp(s.num_channels, s.frame_samples / 2 + 1);
  tr.process(f, sp);
  const speech_features feats(s.sample_rate_hz, s.frame_samples, s.hop_samples);
  const int kb = feats.bin_begin(), ke = feats.bin_end(), w = ke - kb;
  std::vector<cfloat> bins(static_cast<std::size_t>(s.num_channels * w));
  for (int c = 0; c < s.num_channels; ++c)
    for (int k = 0; k < w; ++k) bins[static_cast<std::size_t>(c * w + k)] = sp.channel(c)[kb + k];
  const delay_model model(s);
  std::vector<float> on(static_cast<std::size_t>(w)), off(on.size());
  steer_power(bins.data(), s.num_channels, kb, ke, s.frame_samples, model, src, on.data());
  steer_power(bins.data(), s.num_channels, kb, ke, s.frame_samples, model, vec3{-1.5, -0.8, 0.3}, off.data());
  // High bins (2-4 kHz), where the array resolves directions: the beam at the source keeps the power, the beam
  // at the opposite side loses at least half of it.
  double e_on = 0, e_off = 0;
  for (int k = w / 2; k < w; ++k) {
    e_on += on[static_cast<std::size_t>(k)];
    e_off += off[static_cast<std::size_t>(k)];
  }
  EXPECT_GT(e_on, 2.0 * e_off);
}

TEST(Speech, HarmonicToneIsHarmonicNoiseIsNot) {
  const settings s = test::config("roman.conf");
  speech_features feats(s.sample_rate_hz, s.frame_samples, s.hop_samples);
  const int w = feats.bin_end() - feats.bin_begin();
  const double df = s.sample_rate_hz / s.frame_samples;
  std::vector<float> power(static_cast<std::size_t>(w), 1e-6f);
  for (int k = 0; k < w; ++k) {
    const double hz = (feats.bin_begin() + k) * df;
    const double nearest = std::round(hz / 150.0) * 150.0;
    if (nearest > 0 && std::abs(hz - nearest) < df) power[static_cast<std::size_t>(k)] = 1.0f;
  }
  feats.push(power.data());
  EXPECT_GT(feats.last().harmonicity, 10.0f);
  EXPECT_NEAR(feats.last().f0_hz, 150.0f, 4.0f);
  std::mt19937_64 rng(5);
  std::exponential_distribution<float> ex;
  for (float& p : power) p = ex(rng);
  feats.push(power.data());
  EXPECT_LT(feats.last().harmonicity, 5.0f);
}

/// Frame level, the classifier on the signal steered to the true position: AUC of speech vs each class.
TEST(Speech, FrameLevelAucOnHeldApartScenes) {
  const settings s = test::config("roman.conf");
  const std::string tmp = tmp_dir();
  const std::vector<sd::example> ex = sd::examples(sd::set::eval, 3, 2, 4.0, s.sample_rate_hz, tmp);
  std::vector<float> pos;
  std::vector<std::vector<float>> neg(static_cast<std::size_t>(sd::kind::count));
  for (std::size_t e = 0; e < ex.size(); ++e) {
    const int variant = static_cast<int>(e % 3);  // free field and the eval set's two rooms
    const sim::scene sc = sd::scene_for(ex[e], sd::set::eval, variant, s.sample_rate_hz, tmp);
    const sim::rendering r = sim::render(sc, s);
    const sd::frame_features ff = sd::features_of(r, s, sc.sources[0].positions[0].position_m, ex[e].signal);
    for (const auto& f : ff.f)
      (ex[e].k == sd::kind::speech ? pos : neg[static_cast<std::size_t>(ex[e].k)])
          .push_back(speech_probability(f.data()));
  }
  std::filesystem::remove_all(tmp);
  ASSERT_GT(pos.size(), 100u);
  for (int c = 1; c < static_cast<int>(sd::kind::count); ++c) {
    const double a = sd::auc(pos, neg[static_cast<std::size_t>(c)]);
    std::printf("frame-level AUC speech vs %s: %.4f (%zu speech, %zu %s frames)\n", sd::name(static_cast<sd::kind>(c)),
                a, pos.size(), neg[static_cast<std::size_t>(c)].size(), sd::name(static_cast<sd::kind>(c)));
    EXPECT_GE(a, 0.95) << sd::name(static_cast<sd::kind>(c));
  }
}

/// Track level: each track's mean speech over its life, in the pipeline (tracks found by the tracker, the signal
/// steered to the track's position), on the held-apart scenes: correct when above 0.5 exactly for talkers.
TEST(Speech, TrackLevelMeanIsCorrect) {
  const settings s = test::config("roman.conf");
  const std::string tmp = tmp_dir();
  const std::vector<sd::example> ex = sd::examples(sd::set::eval, 3, 2, 4.0, s.sample_rate_hz, tmp);
  int tracks = 0, correct = 0;
  for (std::size_t e = 0; e < ex.size(); ++e) {
    const int variant = static_cast<int>((e + 1) % 3);
    const sim::scene sc = sd::scene_for(ex[e], sd::set::eval, variant, s.sample_rate_hz, tmp);
    const std::vector<frame_result> rs = run_pipeline(sim::render(sc, s), s);
    for (const auto& [id, life] : lives(rs)) {
      ++tracks;
      const bool ok = (life.mean() > 0.5) == (ex[e].k == sd::kind::speech);
      correct += ok ? 1 : 0;
      if (!ok)
        std::printf("wrong: %s (room %d) track %lld: mean speech %.3f over %d frames\n", ex[e].label.c_str(), variant,
                    static_cast<long long>(id), life.mean(), life.frames);
    }
  }
  std::filesystem::remove_all(tmp);
  const double share = tracks ? static_cast<double>(correct) / tracks : 0.0;
  std::printf("track-level: %d of %d tracks correct (%.1f %%)\n", correct, tracks, 100.0 * share);
  ASSERT_GE(tracks, static_cast<int>(ex.size()));
  EXPECT_GE(share, 0.97);
}

namespace {
/// A talker and another source at once (same level, 90 degrees apart) in the eval set's first room: the mean
/// speech of the track nearest each source (within 25 degrees).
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
  const std::vector<frame_result> rs = run_pipeline(sim::render(sc, s), s);
  std::filesystem::remove_all(tmp);
  double best_a = 180, best_b = 180, speech_a = -1, speech_b = -1;
  for (const auto& [id, life] : lives(rs)) {
    if (life.frames < 10) continue;
    const double da = angle_deg(life.dir_sum, sc.sources[0].positions[0].position_m);
    const double db = angle_deg(life.dir_sum, b.positions[0].position_m);
    std::printf("track %lld: %d frames, %.1f deg from the talker, %.1f from the %s, mean speech %.3f\n",
                static_cast<long long>(id), life.frames, da, db, sd::name(other), life.mean());
    if (da < 25 && da < best_a) best_a = da, speech_a = life.mean();
    if (db < 25 && db < best_b) best_b = db, speech_b = life.mean();
  }
  return {speech_a, speech_b};
}
}  // namespace

TEST(Speech, TalkerNextToAFan) {
  const auto [talker, fan] = talker_and(sd::kind::fan);
  ASSERT_GE(talker, 0.0) << "no track at the talker";
  ASSERT_GE(fan, 0.0) << "no track at the fan";
  EXPECT_GE(talker, 0.8);
  EXPECT_LE(fan, 0.2);
}

TEST(Speech, TalkerNextToMusic) {
  const auto [talker, music] = talker_and(sd::kind::music);
  ASSERT_GE(talker, 0.0) << "no track at the talker";
  ASSERT_GE(music, 0.0) << "no track at the music";
  EXPECT_GE(talker, 0.8);
  EXPECT_LE(music, 0.2);
}
