// SPDX-License-Identifier: MIT
// Fusion of several arrays (src/fuse, docs/fuse.md): triangulation of bearing rays, the fused tracker's
// association (stable ids for two talkers, an array's own id switch, ghosts), a missing array, stamp alignment,
// the fuse lines.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "earshot/fuse/aligner.hpp"
#include "earshot/fuse/fuser.hpp"
#include "earshot/fuse/lines.hpp"
#include "earshot/fuse/triangulate.hpp"

namespace {

using namespace earshot;
using namespace earshot::fuse;

bearing ray_to(vec3 origin, vec3 target, double sigma_deg) {
  bearing b;
  b.origin = origin;
  b.direction = normalized(target - origin);
  b.sigma_rad = deg_to_rad(sigma_deg);
  b.range_m = norm(target - origin);
  return b;
}

/// A direction turned by `deg` about an axis perpendicular to it.
vec3 turned(vec3 d, double deg, vec3 axis_hint = {0, 0, 1}) {
  const vec3 k = normalized(cross(d, axis_hint));
  const double a = deg_to_rad(deg);
  return normalized(std::cos(a) * d + std::sin(a) * cross(k, d));
}

TEST(fuse_triangulate, exact_rays_meet_at_the_source) {
  const vec3 src{3.0, 4.0, 1.6};
  const std::vector<bearing> rays{ray_to({1.75, 1.2, 1.2}, src, 3), ray_to({5.25, 1.2, 1.2}, src, 3)};
  const estimate e = triangulate(rays);
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.position.x, src.x, 1e-9);
  EXPECT_NEAR(e.position.y, src.y, 1e-9);
  EXPECT_NEAR(e.position.z, src.z, 1e-9);
  EXPECT_NEAR(e.chi2, 0.0, 1e-12);
  // 3 degrees at about 3 m: some 0.15 m across each ray, the two rays at about 60 degrees to each other.
  EXPECT_GT(e.sigma_m, 0.1);
  EXPECT_LT(e.sigma_m, 0.5);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(e.covariance(r, c), e.covariance(c, r), 1e-12);
}

TEST(fuse_triangulate, the_more_certain_ray_counts_more) {
  const vec3 src{3.0, 4.0, 1.5};
  bearing a = ray_to({1.0, 1.0, 1.5}, src, 1.0), b = ray_to({6.0, 1.0, 1.5}, src, 10.0);
  b.direction = turned(b.direction, 5.0);  // b is 5 degrees off
  const estimate e = triangulate({a, b});
  ASSERT_TRUE(e.ok);
  // The solution lies (nearly) on a's ray: its perpendicular residual is far below b's.
  const auto perp = [](const bearing& r, vec3 x) {
    const vec3 v = x - r.origin;
    return norm(v - dot(v, r.direction) * r.direction);
  };
  EXPECT_LT(perp(a, e.position), 0.1 * perp(b, e.position));
  EXPECT_GT(perp(b, e.position), 0.1);
}

TEST(fuse_triangulate, parallel_rays_need_a_range_and_behind_is_rejected) {
  const bearing a = ray_to({0, 0, 0}, {5, 0, 0}, 2), b = ray_to({0, 0.001, 0}, {5, 0.001, 0}, 2);
  EXPECT_FALSE(triangulate({a, b}).ok);  // no information along x
  bearing ar = a;
  ar.sigma_range_m = 1.0;
  const estimate e = triangulate({ar, b});
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.position.x, 5.0, 1e-6);
  EXPECT_TRUE(std::isinf(residual2(a, {-1, 0, 0})));
  mat3 m = mat3::identity(2.0), inv;
  m.m[1] = m.m[3] = 0.5;
  ASSERT_TRUE(m.inverse(inv));
  const vec3 v{1, 2, 3};
  const vec3 back = inv * (m * v);
  EXPECT_NEAR(back.x, 1, 1e-12);
  EXPECT_NEAR(back.y, 2, 1e-12);
  EXPECT_NEAR(back.z, 3, 1e-12);
}

// Two arrays and sources, seen with seeded direction noise.
struct world {
  vec3 a{1.75, 1.2, 1.2}, b{5.25, 1.2, 1.2};
  std::mt19937_64 rng{7};
  double noise_deg = 2.0;
  observation see(vec3 origin, vec3 src, long long id) {
    std::normal_distribution<double> n(0.0, noise_deg);
    observation o;
    o.track_id = id;
    o.origin = origin;
    o.direction = turned(turned(normalized(src - origin), n(rng)), n(rng), {1, 0, 0});
    o.range_m = norm(src - origin) * 0.6;  // arrays underestimate distance in reverberation
    return o;
  }
};

TEST(fuse_fuser, two_talkers_keep_their_ids_and_no_ghost_appears) {
  world w;
  fuser f;
  const vec3 s1{2.5, 3.6, 1.6}, s2{4.2, 4.6, 1.5};
  std::map<long long, int> first_seen;  // fused id -> the talker it was first on
  std::size_t max_sources = 0;
  for (int k = 0; k < 200; ++k) {
    const double t = 0.05 * k;
    const vec3 m1 = s1 + vec3{0.01 * k, 0, 0};  // walks 2 m in 10 s
    const std::vector<array_observations> frames{
        {"a", t, {w.see(w.a, m1, 1), w.see(w.a, s2, 2)}},
        {"b", t, {w.see(w.b, s2, 5), w.see(w.b, m1, 6)}},
    };
    const auto out = f.step(t, frames, 2);
    max_sources = std::max(max_sources, out.size());
    for (const auto& s : out) {
      const double d1 = norm(s.position - m1), d2 = norm(s.position - s2);
      const int which = d1 < d2 ? 1 : 2;
      if (!first_seen.count(s.id)) first_seen[s.id] = which;
      EXPECT_EQ(first_seen[s.id], which) << "fused id " << s.id << " changed talker at " << t;
      if (k > 20) {
        EXPECT_LT(std::min(d1, d2), 0.35) << "t " << t;
        EXPECT_EQ(s.arrays, (std::vector<std::string>{"a", "b"}));
      }
    }
    if (k > 10) {
      EXPECT_EQ(out.size(), 2u) << "t " << t;
    }
  }
  EXPECT_EQ(first_seen.size(), 2u);
  EXPECT_EQ(max_sources, 2u);
}

TEST(fuse_fuser, an_arrays_own_id_switch_does_not_move_a_fused_id) {
  world w;
  fuser f;
  const vec3 s1{2.5, 3.6, 1.6}, s2{4.5, 4.4, 1.5};
  std::map<long long, int> source_of;
  for (int k = 0; k < 160; ++k) {
    const double t = 0.05 * k;
    const bool swapped = k >= 80;  // array b's tracker swaps its two ids
    const std::vector<array_observations> frames{
        {"a", t, {w.see(w.a, s1, 1), w.see(w.a, s2, 2)}},
        {"b", t, {w.see(w.b, s1, swapped ? 8 : 7), w.see(w.b, s2, swapped ? 7 : 8)}},
    };
    for (const auto& s : f.step(t, frames, 2)) {
      const int which = norm(s.position - s1) < norm(s.position - s2) ? 1 : 2;
      if (!source_of.count(s.id)) source_of[s.id] = which;
      EXPECT_EQ(source_of[s.id], which) << "t " << t;
    }
  }
  EXPECT_EQ(source_of.size(), 2u);
}

TEST(fuse_fuser, a_missing_array_is_bridged_and_rejoins) {
  world w;
  fuser f;
  const vec3 s1{3.0, 3.8, 1.6};
  long long id = -1;
  for (int k = 0; k < 300; ++k) {
    const double t = 0.05 * k;
    const bool b_missing = k >= 100 && k < 200;  // 5 s
    std::vector<array_observations> frames{{"a", t, {w.see(w.a, s1, 3)}}};
    if (!b_missing) frames.push_back({"b", t, {w.see(w.b, s1, 4)}});
    const auto out = f.step(t, frames, b_missing ? 1 : 2);
    if (k < 10) continue;
    ASSERT_EQ(out.size(), 1u) << "t " << t;
    if (id < 0) id = out[0].id;
    EXPECT_EQ(out[0].id, id) << "t " << t;
    EXPECT_EQ(out[0].arrays.size(), b_missing ? 1u : 2u) << "t " << t;
    EXPECT_LT(norm(out[0].position - s1), b_missing ? 0.6 : 0.3) << "t " << t;
    if (k == 99) {
      EXPECT_LT(out[0].sigma_m, 0.4);
    }
  }
}

// A coasting track (activity low) is the array tracker's prediction: its direction drifts from the source as
// the time since its last active frame grows (here 12 degrees per second, for 1.5 s, at 4.8 m from array a).
// Its uncertainty grows with that time, so (when it counts beside the active array b: coasting_rays_beside_active)
// the fused position follows the active array and the prediction, and stays nearer the source than when a coasting
// ray keeps a fixed sigma (which the keep gate drops only late). By default a coasting ray beside an active one
// does not count in the position at all, which is nearer still.
TEST(fuse_fuser, a_coasting_tracks_ray_weighs_less_as_it_coasts) {
  const vec3 s{5.5, 4.2, 1.5};
  struct errors {
    double mean, worst;
  };
  auto errors_while_coasting = [&](double coast_deg_per_s, bool beside_active) {
    double worst = 0.0;
    world w;
    w.noise_deg = 1.0;
    fuser_options opt;
    opt.coast_sigma_deg_per_s = coast_deg_per_s;
    opt.coasting_rays_beside_active = beside_active;
    fuser f(opt);
    double sum = 0.0;
    int n = 0;
    for (int k = 0; k < 70; ++k) {
      const double t = 0.05 * k;
      observation oa = w.see(w.a, s, 1);
      const double coast_s = std::max(0.0, t - 2.0);
      if (coast_s > 0.0) {
        oa.activity = 0.0;
        oa.direction = turned(oa.direction, 12.0 * coast_s);
      }
      const auto out = f.step(t, {{"a", t, {oa}}, {"b", t, {w.see(w.b, s, 2)}}}, 2);
      EXPECT_EQ(out.size(), k < 2 ? 0u : 1u) << "t " << t;
      if (coast_s > 0.0 && out.size() == 1) {
        sum += norm(out[0].position - s);
        worst = std::max(worst, norm(out[0].position - s));
        ++n;
      }
    }
    EXPECT_GT(n, 25);
    return errors{sum / std::max(1, n), worst};
  };
  const double rate = fuser_options{}.coast_sigma_deg_per_s;
  const errors honest = errors_while_coasting(rate, true);
  const errors fixed = errors_while_coasting(0.0, true);
  const errors dropped = errors_while_coasting(rate, false);
  std::printf("coasting ray: fused error mean %.3f m, worst %.3f m (fixed sigma: %.3f m, %.3f m; not counted beside "
              "the active ray: %.3f m, %.3f m)\n",
              honest.mean, honest.worst, fixed.mean, fixed.worst, dropped.mean, dropped.worst);
  EXPECT_LT(honest.mean, 0.85 * fixed.mean);   // measured 0.67 (seeded, deterministic; 0.75 with the velocity)
  EXPECT_LT(honest.worst, 0.9 * fixed.worst);  // measured 0.72 (0.83 with the velocity)
  EXPECT_LT(dropped.mean, 0.8 * honest.mean);  // measured 0.69 (0.062 m vs 0.090 m)
  EXPECT_LT(dropped.worst, 0.6 * honest.worst);  // measured 0.42 (0.078 m vs 0.187 m)
}

// A standing talker 4.6 m from array a (direction noise 4 degrees) and 2 m from b (1 degree): the fixes wander
// along b's ray with a's noise, and a velocity learnt from that wander (constant_velocity) carries the source along
// b's ray once a falls silent (the last second, b alone). The default prediction (the last position) keeps it.
TEST(fuse_fuser, a_standing_talker_seen_by_one_array_does_not_drift_along_its_ray) {
  const vec3 s{6.0, 3.0, 1.5};
  struct errors {
    double both, alone;
  };
  auto run = [&](bool constant_velocity) {
    world w;
    fuser_options opt;
    opt.constant_velocity = constant_velocity;
    fuser f(opt);
    double both = 0.0, alone = 0.0;
    int nb = 0, na = 0;
    for (int k = 0; k < 100; ++k) {
      const double t = 0.05 * k;
      std::vector<array_observations> frames;
      w.noise_deg = 4.0;
      if (t < 4.0) frames.push_back({"a", t, {w.see(w.a, s, 1)}});
      w.noise_deg = 1.0;
      frames.push_back({"b", t, {w.see(w.b, s, 2)}});
      const auto out = f.step(t, frames, 2);
      if (k < 2) continue;
      EXPECT_EQ(out.size(), 1u) << "t " << t;
      if (out.size() != 1) continue;
      (t < 4.0 ? both : alone) += norm(out[0].position - s);
      ++(t < 4.0 ? nb : na);
    }
    return errors{both / std::max(1, nb), alone / std::max(1, na)};
  };
  const errors held = run(false), moving = run(true);
  std::printf("standing talker: fused error mean %.3f m with both arrays, %.3f m with b alone (constant velocity: "
              "%.3f m, %.3f m)\n",
              held.both, held.alone, moving.both, moving.alone);
  EXPECT_LT(held.alone, 0.15);                // measured 0.116 (seeded, deterministic); with the velocity 0.192
  EXPECT_LT(held.alone, 0.8 * moving.alone);  // measured 0.60
  EXPECT_LT(held.both, 0.1);                  // measured 0.081 (with the velocity 0.083)
}

// Two talkers, each array's tracker then loses one of them (a sees only s1, b only s2), and new tracks come
// back off-target (a towards s2 but 25 degrees off, b towards s1 but 25 degrees off): their rays cross far from
// both talkers and start a source there. Then those tracks settle on their talkers: their rays still cross at
// that point (the ghost), but each passes its own talker, which lacks that array. The rays must go to the
// talkers and the ghost must end: two sources, each fused from both arrays (docs/fuse.md "Ghosts").
TEST(fuse_fuser, a_ghost_at_two_crossing_rays_gives_them_back_to_the_talkers) {
  world w;
  w.noise_deg = 0.5;
  fuser f;
  const vec3 s1{2.0, 3.8, 1.6}, s2{6.0, 3.0, 1.5};
  auto off = [&](vec3 origin, vec3 src, long long id, double deg) {  // turned in azimuth by deg
    observation o = w.see(origin, src, id);
    const double c = std::cos(deg_to_rad(deg)), s = std::sin(deg_to_rad(deg));
    o.direction = {c * o.direction.x - s * o.direction.y, s * o.direction.x + c * o.direction.y, o.direction.z};
    return o;
  };
  std::vector<fused_source> out;
  bool ghost_seen = false;
  for (int k = 0; k < 240; ++k) {
    const double t = 0.05 * k;
    std::vector<array_observations> frames;
    if (k < 40) {  // both arrays see both talkers
      frames = {{"a", t, {w.see(w.a, s1, 1), w.see(w.a, s2, 2)}}, {"b", t, {w.see(w.b, s1, 1), w.see(w.b, s2, 2)}}};
    } else if (k < 60) {  // each array keeps one talker
      frames = {{"a", t, {w.see(w.a, s1, 1)}}, {"b", t, {w.see(w.b, s2, 2)}}};
    } else if (k < 100) {  // new tracks, off-target, settling on their talkers over 1 s
      const double deg = k < 70 ? 25.0 : 25.0 * (100 - k) / 30.0;
      frames = {{"a", t, {w.see(w.a, s1, 1), off(w.a, s2, 3, deg)}},
                {"b", t, {w.see(w.b, s2, 2), off(w.b, s1, 3, -deg)}}};
    } else {  // on their talkers
      frames = {{"a", t, {w.see(w.a, s1, 1), w.see(w.a, s2, 3)}}, {"b", t, {w.see(w.b, s2, 2), w.see(w.b, s1, 3)}}};
    }
    out = f.step(t, frames, 2);
    if (k >= 60 && k < 100 && out.size() == 3) ghost_seen = true;
  }
  EXPECT_TRUE(ghost_seen) << "the scenario no longer makes a source at the crossing of the off-target rays";
  ASSERT_EQ(out.size(), 2u);
  for (const auto& s : out) {
    EXPECT_LT(std::min(norm(s.position - s1), norm(s.position - s2)), 0.3);
    EXPECT_EQ(s.arrays, (std::vector<std::string>{"a", "b"}));
  }
}

TEST(fuse_aligner, frames_are_matched_by_stamp_and_late_ones_dropped) {
  aligner al({"a", "b"}, {0.05, 0.5, 100});
  // b's clock is 20 ms ahead; frames arrive interleaved.
  for (int k = 0; k < 5; ++k) {
    al.push(0, {"", 0.05 * k, {}}, 0.1 * k);
    al.push(1, {"", 0.05 * k + 0.02, {}}, 0.1 * k + 0.01);
  }
  auto steps = al.poll(0.45);
  ASSERT_EQ(steps.size(), 5u);  // an array's first buffered frame is its nearest to the earliest stamp
  for (const auto& s : steps) {
    ASSERT_EQ(s.frames.size(), 2u);
    EXPECT_NEAR(s.frames[1].t_s - s.frames[0].t_s, 0.02, 1e-12);
    EXPECT_TRUE(s.missing.empty());
  }
  // b goes silent: after max_wait_s the steps are made without it.
  al.push(0, {"", 0.25, {}}, 0.5);
  al.push(0, {"", 0.30, {}}, 0.55);
  EXPECT_TRUE(al.poll(0.56).empty());  // b is still live (it sent at 0.41): its frame near 0.25 is waited for
  steps = al.poll(1.0);
  ASSERT_EQ(steps.size(), 2u);
  EXPECT_EQ(steps[0].missing, std::vector<std::string>{"b"});
  EXPECT_EQ(steps[0].num_live, 1);
  // b comes back with an old stamp: late.
  al.push(1, {"", 0.26, {}}, 1.1);
  EXPECT_EQ(al.counts()[1].late, 1u);
  al.end(0);
  al.end(1);
  al.poll(1.2);
  EXPECT_TRUE(al.finished());
}

TEST(fuse_lines, frame_tracks_become_world_rays_and_the_fused_line_has_the_contract_fields) {
  const array_pose p = pose_from_config_text(
      "jack{ max_number_of_channel: 2 micro_1{ posx: 0.1 posy: 0 posz: 0 } micro_2{ posx: -0.1 posy: 0 posz: 0 } }\n"
      "refinement_count{ refinement_distance_count: 1 refinement_distance_1{ refinement_distance: 1 } }\n"
      "array{ name: left pose{ posx: 1 posy: 2 posz: 1.2 yaw: 90 } }\n",
      "test");
  EXPECT_EQ(p.name, "left");
  ASSERT_TRUE(p.has_pose);
  const auto j = nlohmann::json::parse(
      R"({"type":"frame","t":1.25,"tracks":[{"id":3,"x":2,"y":0,"z":0,"activity":0.9,"speech":0.8}]})");
  std::string why;
  const auto obs = observations_from_frame(j, p, why);
  ASSERT_TRUE(obs) << why;
  ASSERT_EQ(obs->tracks.size(), 1u);
  const auto& o = obs->tracks[0];
  EXPECT_NEAR(o.direction.x, 0.0, 1e-12);  // the array's x axis points along the world's y
  EXPECT_NEAR(o.direction.y, 1.0, 1e-12);
  EXPECT_NEAR(o.origin.y, 2.0, 1e-12);
  EXPECT_DOUBLE_EQ(o.range_m, 2.0);
  EXPECT_EQ(o.speech, 0.8);
  EXPECT_FALSE(observations_from_frame(nlohmann::json::parse(R"({"type":"frame","tracks":[]})"), p, why));
  EXPECT_NE(why.find("t"), std::string::npos);

  aligned_step st;
  st.t_s = 1.25;
  st.frames = {*obs};
  st.frames[0].array = "left";
  fused_source s;
  s.id = 4;
  s.position = {1.0, 4.0, 1.2};
  s.sigma_m = 0.123456;
  s.arrays = {"left", "right"};
  const auto line = fused_json(st, {s});
  EXPECT_EQ(line["type"], "fused");
  EXPECT_EQ(line["t"], 1.25);
  ASSERT_EQ(line["sources"].size(), 1u);
  const auto& js = line["sources"][0];
  for (const char* k : {"id", "x", "y", "z", "sigma_m", "arrays", "speech"}) EXPECT_TRUE(js.contains(k)) << k;
  EXPECT_EQ(js["sigma_m"], 0.1235);
  EXPECT_TRUE(js["speech"].is_null());
  EXPECT_EQ(line["stamps"]["left"], 1.25);
}

}  // namespace
