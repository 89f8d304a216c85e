// SPDX-License-Identifier: MIT
// The speech probability (speech/speech.hpp, docs/speech.md) on the `eval` set of tests/tools/speech_data.hpp:
// texts, voices, seeds, rooms and positions the classifier was not fitted on. Needs espeak-ng (scripts/setup.sh
// full): without it the tests fail naming the command.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <map>

#include "earshot/io/json_lines.hpp"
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
    const std::vector<frame_result> rs = sd::run_pipeline(sim::render(sc, s), s);
    for (const auto& [id, life] : sd::lives(rs)) {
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

/// The sector maps' speech array: the cell holding a track has the track's speech, every other cell 0.
TEST(Speech, SectorCellsCarryTheirTracksSpeech) {
  const settings s = test::config("roman.conf");
  pipeline p(s);
  p.keep_maps(true);
  frame_result r;
  const vec3 src = from_spherical_deg(60, 5, 1.5);
  for (int f = 0; f < 8; ++f) p.process(test::point_source_frame(s, src, 200 + static_cast<std::uint64_t>(f), 30.0), r);
  ASSERT_EQ(r.tracks.count, 1);
  r.tracks.items[0].speech = 0.75f;  // as if it were a talker: the cell must carry it
  const nlohmann::json j = frame_json(r, &p.sectors());
  int layer = 0, sector = 0, field = 0;
  p.sectors().cell_of(r.tracks.items[0].position.position, layer, sector, field);
  int nonzero = 0;
  for (int l = 0; l < p.sectors().num_layers(); ++l)
    for (int sc = 0; sc < p.sectors().num_sectors(); ++sc)
      for (int f = 0; f < p.sectors().num_fields(); ++f) {
        const double v = j["sector_maps"][l]["speech"][sc][f].get<double>();
        if (v != 0.0) ++nonzero;
        if (l == layer && sc == sector && f == field) {
          EXPECT_DOUBLE_EQ(v, 0.75);
        }
      }
  EXPECT_EQ(nonzero, 1);
}
