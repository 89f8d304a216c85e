// SPDX-License-Identifier: MIT
// Unit tests of the tracker stage (track/): the random numbers, P_q, the particle filter on fixed synthetic
// observations with a seeded RNG (confirmation, accuracy, motion, removal, re-identification, clutter, several
// sources, repeatability), the potential-source search on synthetic point sources (frequency domain and the
// time-domain fallback), the tracker{} config block and the frame line's tracks.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "earshot/beam/potential.hpp"
#include "earshot/beam/srp.hpp"
#include "earshot/config/tree.hpp"
#include "earshot/core/error.hpp"
#include "earshot/io/json_lines.hpp"
#include "earshot/pipeline/pipeline.hpp"
#include "earshot/track/random.hpp"
#include "earshot/track/tracker.hpp"
#include "support.hpp"

using namespace earshot;

namespace {

settings roman() {
  static const settings s = test::config("roman.conf");
  return s;
}

/// Synthetic observations of sources at given (azimuth, elevation, distance), with seeded direction noise.
class observer {
 public:
  explicit observer(std::uint64_t seed, double sigma_deg = 1.5) : rng_(seed), noise_(0.0, sigma_deg) {}
  potential_source see(vec3 aed, float probability = 0.99f) {
    potential_source p;
    p.position = from_spherical_deg(aed.x + noise_(rng_), aed.y + noise_(rng_), aed.z);
    p.probability = probability;
    p.snr = 20.0f;
    p.energy = 0.1f;
    return p;
  }
  /// A potential source with a low P_q somewhere at random (noise).
  potential_source clutter(float probability = 0.02f) {
    std::uniform_real_distribution<double> az(-180, 180), el(-60, 60), d(0.4, 6);
    potential_source p;
    p.position = from_spherical_deg(az(rng_), el(rng_), d(rng_));
    p.probability = probability;
    p.novelty = probability;
    p.snr = 2.0f;
    return p;
  }

 private:
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_;
};

potential_set set_of(std::initializer_list<potential_source> items) {
  potential_set s;
  for (const auto& p : items) s.items[static_cast<std::size_t>(s.count++)] = p;
  return s;
}

const track* find_track(const track_set& t, std::int64_t id) {
  for (int i = 0; i < t.count; ++i)
    if (t.items[static_cast<std::size_t>(i)].id == id) return &t.items[static_cast<std::size_t>(i)];
  return nullptr;
}

double error_deg(const track& t, vec3 aed) {
  return angle_between_deg(t.position.position, from_spherical_deg(aed.x, aed.y, aed.z));
}

}  // namespace

TEST(track_rng, repeats_with_a_seed_and_is_standard_normal) {
  track_rng a(7), b(7), c(8);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const std::uint64_t x = a.next();
    EXPECT_EQ(x, b.next());
    differs = differs || x != c.next();
  }
  EXPECT_TRUE(differs);
  track_rng g(3);
  double sum = 0, sq = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double v = g.normal();
    sum += v;
    sq += v * v;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sq / n, 1.0, 0.01);
  for (int i = 0; i < 1000; ++i) {
    const double u = g.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
  }
}

// The ziggurat against the standard normal over 4 * 10^6 draws. Every tolerance is 5 standard errors of the
// sampled statistic (binomial for fractions), so a wrong table, a wrong wedge test or a missing tail fails.
TEST(track_rng, ziggurat_normal_matches_the_standard_normal) {
  track_rng g(11);
  const int n = 4000000;
  const double sn = static_cast<double>(n);
  const auto upper = [](double a) { return 0.5 * std::erfc(a / std::sqrt(2.0)); };  // P(Z > a)
  const auto tol = [&](double p) { return 5.0 * std::sqrt(p * (1.0 - p) / sn); };
  const int bins = 32;  // width 0.25 over [-4, 4)
  std::vector<double> hist(bins, 0.0);
  double sum = 0, sq = 0, positive = 0, above2 = 0, below2 = 0, beyond3 = 0, tail = 0, tail_far = 0;
  const double r = track_rng::tail_start;
  for (int i = 0; i < n; ++i) {
    const double v = g.normal();
    ASSERT_TRUE(std::isfinite(v));
    sum += v;
    sq += v * v;
    positive += v > 0;
    above2 += v > 2;
    below2 += v < -2;
    beyond3 += std::abs(v) > 3;
    tail += std::abs(v) > r;  // only the tail path returns these
    tail_far += std::abs(v) > r + 0.5;
    if (v >= -4 && v < 4) hist[static_cast<std::size_t>((v + 4) * 4)] += 1;
  }
  EXPECT_NEAR(sum / sn, 0.0, 5.0 / std::sqrt(sn));
  EXPECT_NEAR(sq / sn, 1.0, 5.0 * std::sqrt(2.0 / sn));
  EXPECT_NEAR(positive / sn, 0.5, tol(0.5));
  EXPECT_NEAR(above2 / sn, upper(2), tol(upper(2)));
  EXPECT_NEAR(below2 / sn, upper(2), tol(upper(2)));
  EXPECT_NEAR((above2 - below2) / sn, 0.0, 5.0 * std::sqrt(2.0 * upper(2) / sn));
  EXPECT_NEAR(beyond3 / sn, 2 * upper(3), tol(2 * upper(3)));
  EXPECT_GT(tail, 0.0);
  EXPECT_NEAR(tail / sn, 2 * upper(r), tol(2 * upper(r)));
  // Within the tail, the fall beyond r + 0.5 (about 17 % of the tail, so the tail is not just r + small).
  const double far = upper(r + 0.5) / upper(r);
  EXPECT_NEAR(tail_far / tail, far, 5.0 * std::sqrt(far * (1 - far) / tail));
  for (int b = 0; b < bins; ++b) {
    const double lo = -4 + 0.25 * b, p = upper(lo) - upper(lo + 0.25);
    EXPECT_NEAR(hist[static_cast<std::size_t>(b)] / sn, p, tol(p)) << "bin [" << lo << ", " << lo + 0.25 << ")";
  }
}

// The layers' recursion closes at the peak: the top layer (inner edge 0) has the same area as the others, the base
// rectangle's area is layer_area, and the edges fall from tail_start to the peak.
TEST(track_rng, ziggurat_layers_have_equal_areas) {
  const track_rng g(1);
  const auto f = [](double x) { return std::exp(-0.5 * x * x); };
  const double a = track_rng::layer_area;
  EXPECT_NEAR(g.edge(0) * f(track_rng::tail_start), a, 1e-6 * a);
  EXPECT_NEAR(g.edge(1), track_rng::tail_start, 1e-6);
  for (int i = 1; i + 1 < track_rng::layers; ++i) {
    EXPECT_LT(g.edge(i + 1), g.edge(i));
    EXPECT_NEAR(g.edge(i) * (f(g.edge(i + 1)) - f(g.edge(i))), a, 1e-4 * a) << "layer " << i;
  }
  const double top = g.edge(track_rng::layers - 1);
  EXPECT_GT(top, 0.0);
  EXPECT_NEAR(top * (1.0 - f(top)), a, 1e-5 * a);
}

TEST(potential, probability_is_a_logistic_in_snr_around_the_threshold) {
  EXPECT_LT(source_probability(1.0f, 6.0f), 0.01f);  // noise alone
  EXPECT_NEAR(source_probability(6.0f, 6.0f), 0.5f, 1e-6f);
  EXPECT_GT(source_probability(12.0f, 6.0f), 0.99f);
  EXPECT_LT(source_probability(5.0f, 6.0f), source_probability(5.5f, 6.0f));
  EXPECT_EQ(source_probability(NAN, 6.0f), 0.0f);
}

TEST(tracker, confirms_a_fixed_source_after_confirm_frames_and_locates_it) {
  settings s = roman();
  s.tracker.confirm_frames = 3;
  tracker tr(s);
  observer obs(1);
  const vec3 src{40, 15, 1.5};
  track_set out;
  for (int f = 0; f < 60; ++f) {
    tr.process(set_of({obs.see(src)}), out);
    if (f < 2) {
      EXPECT_EQ(out.count, 0) << "frame " << f;
    } else {
      ASSERT_EQ(out.count, 1) << "frame " << f;
      EXPECT_EQ(out.items[0].id, 1);
    }
  }
  const track& t = out.items[0];
  EXPECT_LT(error_deg(t, src), 1.0);
  EXPECT_GT(t.activity, 0.9f);
  EXPECT_GT(t.existence, 0.9f);
  EXPECT_LT(norm(t.velocity_m_s), 0.2);  // still
  EXPECT_GT(t.position.distance_m, 0.4);
  EXPECT_LT(t.position.distance_m, 5.0);
}

TEST(tracker, removes_a_track_between_0_8_and_1_s_after_its_last_observation) {
  const settings s = roman();
  const double hop_s = s.hop_samples / s.sample_rate_hz;
  tracker tr(s);
  observer obs(2);
  track_set out;
  for (int f = 0; f < 40; ++f) tr.process(set_of({obs.see({-100, 0, 2})}), out);
  ASSERT_EQ(out.count, 1);
  int frames = 0;
  while (out.count > 0 && frames < 100) {
    tr.process(set_of({}), out);
    ++frames;
    if (out.count > 0) {
      EXPECT_LT(out.items[0].activity, 0.2f);  // silent, but still there
    }
  }
  const double removed_after_s = frames * hop_s;
  EXPECT_GE(removed_after_s, 0.8);  // survives a talker's pause
  EXPECT_LE(removed_after_s, 1.0);
  EXPECT_EQ(tr.num_tracks(), 0);
}

TEST(tracker, survives_a_short_pause_without_a_new_id) {
  tracker tr(roman());
  observer obs(3);
  track_set out;
  const vec3 src{150, -10, 1.2};
  for (int f = 0; f < 30; ++f) tr.process(set_of({obs.see(src)}), out);
  for (int f = 0; f < 14; ++f) tr.process(set_of({}), out);  // 0.7 s pause
  for (int f = 0; f < 10; ++f) tr.process(set_of({obs.see(src)}), out);
  ASSERT_EQ(out.count, 1);
  EXPECT_EQ(out.items[0].id, 1);
  EXPECT_GT(out.items[0].activity, 0.9f);
}

namespace {

/// The ids of the tracks around a pause.
struct pause_ids {
  std::int64_t before = 0, after = 0;  // 0: not one track
  bool removed = false;                // no track was held at the end of the pause
  int most_reported = 0;               // most tracks reported in a frame after the pause
  int held_after = 0;                  // tracks held at the end (tentative included)
  double error_after_deg = 180;        // the last reported track's error from the resumed source
};

/// A source at azimuth 30 observed for 2 s, then nothing for pause_s, then a source at resume_azimuth for 1 s.
pause_ids ids_across_a_pause(const settings& s, double pause_s, double resume_azimuth) {
  const double hop_s = s.hop_samples / s.sample_rate_hz;
  const auto frames = [&](double t) { return static_cast<int>(std::lround(t / hop_s)); };
  tracker tr(s);
  observer obs(12);
  track_set out;
  pause_ids r;
  for (int f = 0; f < frames(2.0); ++f) tr.process(set_of({obs.see({30, 0, 1.5})}), out);
  if (out.count == 1) r.before = out.items[0].id;
  for (int f = 0; f < frames(pause_s); ++f) tr.process(set_of({}), out);
  r.removed = out.count == 0 && tr.num_tracks() == 0;
  for (int f = 0; f < frames(1.0); ++f) {
    tr.process(set_of({obs.see({resume_azimuth, 0, 1.5})}), out);
    r.most_reported = std::max(r.most_reported, out.count);
  }
  if (out.count == 1) {
    r.after = out.items[0].id;
    r.error_after_deg = error_deg(out.items[0], {resume_azimuth, 0, 1.5});
  }
  r.held_after = tr.num_tracks();
  return r;
}

}  // namespace

TEST(tracker, a_source_that_resumes_at_its_place_after_its_removal_keeps_its_id) {
  const pause_ids r = ids_across_a_pause(roman(), 1.5, 30);  // the removal hold is 0.9 s
  EXPECT_TRUE(r.removed);
  EXPECT_EQ(r.before, 1);
  EXPECT_EQ(r.after, 1);
}

TEST(tracker, a_source_heard_again_near_its_lost_track_keeps_the_id_and_the_lost_track_goes) {
  // The source falls silent for 0.7 s (its track is held: not yet removed) and is heard again 25 degrees from
  // where it was last heard (as after a drift while the map's peak sat elsewhere): too far for the old track to
  // take the observations, so a new track starts there; on confirmation it takes the lost track's id (within
  // reidentify_deg, 30 here), and the lost track is removed at once.
  settings s = roman();
  s.tracker.reidentify_deg = 30;
  const pause_ids r = ids_across_a_pause(s, 0.7, 55);
  EXPECT_FALSE(r.removed);  // held: removed 0.9 s after the last observation
  EXPECT_EQ(r.before, 1);
  EXPECT_EQ(r.most_reported, 1);
  EXPECT_EQ(r.after, 1);
  EXPECT_LT(r.error_after_deg, 3.0);
  EXPECT_EQ(r.held_after, 1);
}

TEST(tracker, a_source_that_resumes_40_degrees_away_gets_a_new_id) {
  const pause_ids r = ids_across_a_pause(roman(), 1.5, 70);
  EXPECT_TRUE(r.removed);
  EXPECT_EQ(r.before, 1);
  EXPECT_EQ(r.after, 2);
}

TEST(tracker, a_source_that_resumes_later_than_reidentify_s_gets_a_new_id) {
  const settings s = roman();
  ASSERT_DOUBLE_EQ(s.tracker.reidentify_s, 2.0);
  const pause_ids r = ids_across_a_pause(s, 3.0, 30);  // removed 0.9 s into the pause, confirmed 2.25 s later
  EXPECT_TRUE(r.removed);
  EXPECT_EQ(r.before, 1);
  EXPECT_EQ(r.after, 2);
}

TEST(tracker, reidentify_s_0_gives_every_new_track_a_new_id) {
  settings s = roman();
  s.tracker.reidentify_s = 0;
  const pause_ids r = ids_across_a_pause(s, 1.5, 30);
  EXPECT_TRUE(r.removed);
  EXPECT_EQ(r.before, 1);
  EXPECT_EQ(r.after, 2);
}

TEST(tracker, two_sources_removed_together_each_get_their_own_id_back) {
  // With reidentify_deg 60 both removed tracks are candidates for each new one: the closest in angle wins.
  for (const double deg : {10.0, 60.0}) {
    SCOPED_TRACE(deg);
    settings s = roman();
    s.tracker.reidentify_deg = deg;
    tracker tr(s);
    observer obs(13);
    track_set out;
    const vec3 a{30, 0, 1.5}, b{-10, 0, 2.5};
    // As with two talkers: the louder source alternates, the other is a secondary maximum.
    const auto both = [&](int frames, bool a_leads) {
      for (int f = 0; f < frames; ++f) {
        const bool a_first = ((f / 7) % 2 == 0) == a_leads;
        potential_source first = obs.see(a_first ? a : b), second = obs.see(a_first ? b : a, 0.8f);
        second.novelty = 0.5f;
        tr.process(set_of({first, second}), out);
      }
    };
    const auto id_near = [&](vec3 at) -> std::int64_t {
      for (int i = 0; i < out.count; ++i)
        if (error_deg(out.items[static_cast<std::size_t>(i)], at) < 5.0)
          return out.items[static_cast<std::size_t>(i)].id;
      return 0;
    };
    both(40, true);
    ASSERT_EQ(out.count, 2);
    const std::int64_t id_a = id_near(a), id_b = id_near(b);
    ASSERT_NE(id_a, 0);
    ASSERT_NE(id_b, 0);
    for (int f = 0; f < 30; ++f) tr.process(set_of({}), out);  // 1.5 s: both removed
    EXPECT_EQ(out.count, 0);
    EXPECT_EQ(tr.num_tracks(), 0);
    both(40, false);  // b's track comes back first, with a's removed track 40 degrees away
    ASSERT_EQ(out.count, 2);
    EXPECT_EQ(id_near(a), id_a);
    EXPECT_EQ(id_near(b), id_b);
  }
}

TEST(tracker, follows_a_source_moving_at_30_degrees_per_second) {
  const settings s = roman();
  const double hop_s = s.hop_samples / s.sample_rate_hz;
  tracker tr(s);
  observer obs(4);
  track_set out;
  double worst_late = 0;
  for (int f = 0; f < 120; ++f) {
    const vec3 src{-60 + 30 * f * hop_s, 5, 2};
    tr.process(set_of({obs.see(src)}), out);
    ASSERT_LE(out.count, 1);
    if (f >= 40) {
      ASSERT_EQ(out.count, 1);
      EXPECT_EQ(out.items[0].id, 1);
      worst_late = std::max(worst_late, error_deg(out.items[0], src));
    }
  }
  EXPECT_LT(worst_late, 5.0);
  // Moving towards +y at about 2 m * 0.52 rad/s.
  const vec3 v = out.items[0].velocity_m_s;
  const vec3 tangent = from_spherical_deg(out.items[0].position.azimuth_deg + 90, 0, 1);
  EXPECT_GT(dot(v, tangent), 0.5);
}

TEST(tracker, ignores_clutter_with_low_probabilities) {
  tracker tr(roman());
  observer obs(5);
  track_set out;
  std::set<std::int64_t> ids;
  for (int f = 0; f < 400; ++f) {
    tr.process(set_of({obs.clutter(), obs.clutter(), obs.clutter(), obs.clutter()}), out);
    for (int i = 0; i < out.count; ++i) ids.insert(out.items[static_cast<std::size_t>(i)].id);
  }
  EXPECT_TRUE(ids.empty());
  // A real source among the clutter: exactly one track.
  for (int f = 0; f < 100; ++f) {
    tr.process(set_of({obs.see({10, 20, 1}), obs.clutter(), obs.clutter(), obs.clutter()}), out);
    for (int i = 0; i < out.count; ++i) ids.insert(out.items[static_cast<std::size_t>(i)].id);
  }
  EXPECT_EQ(ids.size(), 1u);
  ASSERT_EQ(out.count, 1);
  EXPECT_LT(error_deg(out.items[0], {10, 20, 1}), 2.0);
}

TEST(tracker, keeps_two_sources_apart_with_stable_ids) {
  tracker tr(roman());
  observer obs(6);
  track_set out;
  const vec3 a{30, 0, 1.5}, b{-40, 10, 2.5};
  for (int f = 0; f < 200; ++f) {
    // The louder source alternates, as with two talkers; the other is a secondary maximum or absent.
    const bool a_first = (f / 7) % 2 == 0;
    potential_source first = obs.see(a_first ? a : b), second = obs.see(a_first ? b : a, 0.8f);
    second.novelty = 0.5f;
    if (f % 5 == 4)
      tr.process(set_of({first}), out);
    else
      tr.process(set_of({first, second}), out);
  }
  ASSERT_EQ(out.count, 2);
  const track* t1 = find_track(out, 1);
  const track* t2 = find_track(out, 2);
  ASSERT_NE(t1, nullptr);
  ASSERT_NE(t2, nullptr);
  // Ids 1 and 2 only: each source kept its track.
  const double e1a = error_deg(*t1, a), e1b = error_deg(*t1, b);
  const double e2a = error_deg(*t2, a), e2b = error_deg(*t2, b);
  EXPECT_LT(std::min(e1a + e2b, e1b + e2a), 4.0);
}

TEST(tracker, a_secondary_maximum_alone_does_not_start_a_track_without_novelty) {
  tracker tr(roman());
  observer obs(7);
  track_set out;
  for (int f = 0; f < 100; ++f) {
    potential_source residue = obs.see({70, 0, 0.4}, 0.99f);
    residue.novelty = 0.05f;  // what the suppression of a stronger source left
    tr.process(set_of({obs.see({0, 0, 2}), residue}), out);
  }
  ASSERT_EQ(out.count, 1);
  EXPECT_LT(error_deg(out.items[0], {0, 0, 2}), 2.0);
}

TEST(tracker, same_seed_repeats_exactly_and_another_seed_differs) {
  settings s = roman();
  auto run = [&](int seed) {
    s.tracker.seed = seed;
    tracker tr(s);
    observer obs(8);
    track_set out;
    std::vector<double> trace;
    for (int f = 0; f < 80; ++f) {
      tr.process(set_of({obs.see({-20, 30, 0.8}), obs.see({120, 0, 3}, 0.9f)}), out);
      for (int i = 0; i < out.count; ++i) {
        trace.push_back(out.items[static_cast<std::size_t>(i)].position.position.x);
        trace.push_back(out.items[static_cast<std::size_t>(i)].velocity_m_s.y);
      }
    }
    return trace;
  };
  const auto a = run(11), b = run(11), c = run(12);
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

TEST(tracker, gives_sources_elsewhere_new_ids_and_holds_at_most_max_sources) {
  settings s = roman();
  s.tracker.max_sources = 3;
  tracker tr(s);
  observer obs(9);
  track_set out;
  std::set<std::int64_t> seen;
  std::int64_t last_max = 0;
  for (int round = 0; round < 4; ++round) {
    const vec3 src{-150.0 + 70 * round, 0, 1.5};
    for (int f = 0; f < 30; ++f) tr.process(set_of({obs.see(src)}), out);
    ASSERT_EQ(out.count, 1);
    EXPECT_GT(out.items[0].id, last_max);  // a new source gets a new id
    last_max = out.items[0].id;
    seen.insert(out.items[0].id);
    for (int f = 0; f < 40; ++f) tr.process(set_of({}), out);  // gone
    EXPECT_EQ(out.count, 0);
  }
  EXPECT_EQ(seen.size(), 4u);
  // Five simultaneous sources, room for three.
  for (int f = 0; f < 40; ++f) {
    potential_set ps;
    for (int k = 0; k < 5; ++k) ps.items[static_cast<std::size_t>(ps.count++)] = obs.see({-160.0 + 70 * k, 0, 1.5});
    tr.process(ps, out);
    EXPECT_LE(tr.num_tracks(), 3);
  }
  EXPECT_EQ(out.count, 3);
}

TEST(tracker, disabled_tracker_reports_nothing) {
  settings s = roman();
  s.tracker.enabled = false;
  tracker tr(s);
  observer obs(10);
  track_set out;
  for (int f = 0; f < 10; ++f) tr.process(set_of({obs.see({0, 0, 1})}), out);
  EXPECT_EQ(out.count, 0);
}

namespace {

/// Two white-noise point sources summed (independent signals), plus sensor noise.
audio_frame two_sources(const settings& s, vec3 a, vec3 b, std::uint64_t seed) {
  audio_frame fa = test::point_source_frame(s, a, seed, 40.0);
  const audio_frame fb = test::point_source_frame(s, b, seed + 1000, 40.0);
  for (std::size_t i = 0; i < fa.samples.size(); ++i) fa.samples[i] += fb.samples[i];
  return fa;
}

}  // namespace

TEST(potential, finds_two_simultaneous_sources_by_suppression) {
  settings s = roman();
  pipeline p(s);
  const vec3 a = from_spherical_deg(30, 10, 1.5), b = from_spherical_deg(-60, 0, 2.0);
  frame_result r;
  p.process(two_sources(s, a, b, 21), r);
  ASSERT_GE(r.potential.count, 2);  // up to Q = 4; weak maxima after the two sources may be left out
  const auto& q = r.potential.items;
  const double e0 = std::min(angle_between_deg(q[0].position, a), angle_between_deg(q[0].position, b));
  const double e1 = std::min(angle_between_deg(q[1].position, a), angle_between_deg(q[1].position, b));
  EXPECT_LT(e0, 3.0);
  EXPECT_LT(e1, 5.0);
  EXPECT_GT(angle_between_deg(q[0].position, q[1].position), 60.0);  // one of each
  EXPECT_GT(q[0].probability, 0.99f);
  EXPECT_GT(q[1].probability, 0.9f);
  EXPECT_GT(q[1].novelty, 0.5f);
  for (int k = 2; k < r.potential.count; ++k)
    EXPECT_LT(q[static_cast<std::size_t>(k)].novelty, 0.5f) << k;  // nothing new left
  // The pipeline's own map is not touched by the search.
  EXPECT_EQ(find_peak(p.energies()).index, r.grid_max_index);
}

TEST(potential, one_source_leaves_only_unlikely_secondary_maxima) {
  settings s = roman();
  pipeline p(s);
  frame_result r;
  p.process(test::point_source_frame(s, from_spherical_deg(-120, 20, 1.2), 22, 30.0), r);
  ASSERT_GE(r.potential.count, 1);
  EXPECT_GT(r.potential.items[0].probability, 0.99f);
  for (int q = 1; q < r.potential.count; ++q)
    EXPECT_LT(r.potential.items[static_cast<std::size_t>(q)].novelty, 0.5f) << q;
}

TEST(potential, silence_mostly_stops_the_search_at_the_first_maximum) {
  settings s = roman();
  pipeline p(s);
  audio_frame f(s.num_channels, s.frame_samples);
  std::mt19937 rng(24);
  std::normal_distribution<float> n;
  frame_result r;
  int total = 0, single = 0;
  const int frames = 40;
  for (int k = 0; k < frames; ++k) {
    for (auto& v : f.samples) v = n(rng);  // independent noise on every microphone
    p.process(f, r);
    total += r.potential.count;
    single += r.potential.count == 1 ? 1 : 0;
    for (int q = 0; q < r.potential.count; ++q)
      EXPECT_LT(r.potential.items[static_cast<std::size_t>(q)].probability, 0.5f);
  }
  std::printf("noise: %d of %d frames searched no further than the first maximum, %.2f maxima per frame\n", single,
              frames, static_cast<double>(total) / frames);
  EXPECT_GE(single, frames / 2);
}

TEST(potential, time_domain_beamformer_falls_back_to_masking) {
  settings s = roman();
  s.domain = beam_domain::time;
  s.recursion_depth = 2;  // the time-domain beamformer is slow
  s.radii_m = {1.5};
  pipeline p(s);
  const vec3 a = from_spherical_deg(30, 10, 1.5), b = from_spherical_deg(-90, 0, 1.5);
  frame_result r;
  p.process(two_sources(s, a, b, 23), r);
  ASSERT_EQ(r.potential.count, 4);
  const auto& q = r.potential.items;
  const double e0 = std::min(angle_between_deg(q[0].position, a), angle_between_deg(q[0].position, b));
  const double e1 = std::min(angle_between_deg(q[1].position, a), angle_between_deg(q[1].position, b));
  EXPECT_LT(e0, 6.0);
  EXPECT_LT(e1, 6.0);
  EXPECT_GT(angle_between_deg(q[0].position, q[1].position), 90.0);
  // Each later maximum lies outside the masks of the earlier ones.
  for (int i = 1; i < 4; ++i)
    for (int j = 0; j < i; ++j)
      EXPECT_GT(angle_between_deg(q[static_cast<std::size_t>(i)].position, q[static_cast<std::size_t>(j)].position),
                potential_finder::mask_deg - 4.0);
}

TEST(pipeline_tracks, frame_lines_carry_the_tracks) {
  settings s = roman();
  pipeline p(s);
  frame_result r;
  const vec3 src = from_spherical_deg(-45, 5, 1.5);
  for (int f = 0; f < 8; ++f) p.process(test::point_source_frame(s, src, 100 + static_cast<std::uint64_t>(f), 30.0), r);
  ASSERT_EQ(r.tracks.count, 1);
  const nlohmann::json j = frame_json(r, nullptr);
  ASSERT_TRUE(j["tracks"].is_array());
  ASSERT_EQ(j["tracks"].size(), 1u);
  const auto& t = j["tracks"][0];
  for (const char* key :
       {"id", "x", "y", "z", "azimuth", "elevation", "distance", "vx", "vy", "vz", "activity", "speech"})
    EXPECT_TRUE(t.contains(key)) << key;
  EXPECT_EQ(t["id"].get<int>(), 1);
  EXPECT_LT(t["speech"].get<double>(), 0.2) << "white noise is not a talker";
  EXPECT_NEAR(t["azimuth"].get<double>(), -45.0, 2.0);
  EXPECT_GT(t["activity"].get<double>(), 0.9);

  s.tracker.enabled = false;
  pipeline off(s);
  for (int f = 0; f < 8; ++f)
    off.process(test::point_source_frame(s, src, 100 + static_cast<std::uint64_t>(f), 30.0), r);
  EXPECT_EQ(r.tracks.count, 0);
  EXPECT_EQ(r.potential.count, 0);
  EXPECT_TRUE(frame_json(r, nullptr)["tracks"].empty());
}

namespace {

settings with_tracker_block(const std::string& block) {
  const std::string text =
      "jack{ max_number_of_channel: 4 sample_rate: 48000\n"
      "  micro_1{ posx: 0.1 posy: 0 posz: 0 } micro_2{ posx: -0.1 posy: 0 posz: 0 }\n"
      "  micro_3{ posx: 0 posy: 0.1 posz: 0 } micro_4{ posx: 0 posy: 0 posz: 0.1 } }\n"
      "refinement_count{ refinement_distance_count: 1 refinement_distance_1{ refinement_distance: 1 } }\n" +
      block + "\n";
  return settings_from_tree(config::parse_text(text, "t.conf"), "t.conf");
}

std::string problems_of(const std::string& block) {
  try {
    with_tracker_block(block);
  } catch (const input_error& e) {
    std::string all;
    for (const auto& d : e.problems()) all += d.to_string() + "\n";
    return all;
  }
  return "";
}

}  // namespace

TEST(tracker_config, defaults_values_and_round_trip) {
  const settings d = with_tracker_block("");
  EXPECT_TRUE(d.tracker.enabled);
  EXPECT_EQ(d.tracker.potential_sources, 4);
  EXPECT_EQ(d.tracker.particles, 500);
  EXPECT_DOUBLE_EQ(d.tracker.reidentify_s, 2.0);
  EXPECT_DOUBLE_EQ(d.tracker.reidentify_deg, 20.0);
  const settings s = with_tracker_block(
      "tracker{ enabled: off potential_sources: 2 particles: 200 seed: 9 max_sources: 5 suppress_samples: 3\n"
      " direction_sigma_deg: 4 inverse_distance_sigma: 1.5 new_source_prior: 0.2 confirm_frames: 4\n"
      " remove_after_s: 0.3 reidentify_s: 1.5 reidentify_deg: 15 resample_threshold: 0.6 }");
  EXPECT_FALSE(s.tracker.enabled);
  EXPECT_EQ(s.tracker.potential_sources, 2);
  EXPECT_EQ(s.tracker.particles, 200);
  EXPECT_EQ(s.tracker.seed, 9);
  EXPECT_EQ(s.tracker.max_sources, 5);
  EXPECT_DOUBLE_EQ(s.tracker.suppress_samples, 3.0);
  EXPECT_DOUBLE_EQ(s.tracker.direction_sigma_deg, 4.0);
  EXPECT_DOUBLE_EQ(s.tracker.inverse_distance_sigma, 1.5);
  EXPECT_DOUBLE_EQ(s.tracker.new_source_prior, 0.2);
  EXPECT_EQ(s.tracker.confirm_frames, 4);
  EXPECT_DOUBLE_EQ(s.tracker.remove_after_s, 0.3);
  EXPECT_DOUBLE_EQ(s.tracker.reidentify_s, 1.5);
  EXPECT_DOUBLE_EQ(s.tracker.reidentify_deg, 15.0);
  EXPECT_DOUBLE_EQ(s.tracker.resample_threshold, 0.6);
  // --print-config output reads back to the same tracker settings.
  const settings back = settings_from_tree(config::parse_text(to_config_text(s), "p.conf"), "p.conf");
  EXPECT_EQ(back.tracker.enabled, s.tracker.enabled);
  EXPECT_EQ(back.tracker.particles, s.tracker.particles);
  EXPECT_EQ(back.tracker.seed, s.tracker.seed);
  EXPECT_DOUBLE_EQ(back.tracker.remove_after_s, s.tracker.remove_after_s);
  EXPECT_DOUBLE_EQ(back.tracker.reidentify_s, s.tracker.reidentify_s);
  EXPECT_DOUBLE_EQ(back.tracker.reidentify_deg, s.tracker.reidentify_deg);
  EXPECT_DOUBLE_EQ(back.tracker.inverse_distance_sigma, s.tracker.inverse_distance_sigma);
}

TEST(tracker_config, every_bad_value_is_reported_with_its_key_path) {
  const std::string all = problems_of(
      "tracker{\n enabled: maybe\n particles: 5\n potential_sources: 9\n remove_after_s: -1\n"
      " new_source_prior: 1\n partcles: 100\n reidentify_s: 61\n reidentify_deg: 0\n}");
  EXPECT_NE(all.find("tracker.enabled"), std::string::npos) << all;
  EXPECT_NE(all.find("tracker.particles"), std::string::npos) << all;
  EXPECT_NE(all.find("tracker.potential_sources"), std::string::npos) << all;
  EXPECT_NE(all.find("tracker.remove_after_s"), std::string::npos) << all;
  EXPECT_NE(all.find("tracker.new_source_prior"), std::string::npos) << all;
  EXPECT_NE(all.find("tracker.reidentify_s"), std::string::npos) << all;
  EXPECT_NE(all.find("tracker.reidentify_deg"), std::string::npos) << all;
  EXPECT_NE(all.find("did you mean 'particles'"), std::string::npos) << all;
  EXPECT_NE(all.find("t.conf:7:"), std::string::npos) << all;  // file:line of particles: 5
}
