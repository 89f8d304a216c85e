// SPDX-License-Identifier: MIT
// Grid, delay model and TDOA tables, the noise cross-spectrum estimator and the SRP beamformer (frequency and time
// domain) on exact point-source frames.
#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "earshot/beam/grid.hpp"
#include "earshot/beam/peak.hpp"
#include "earshot/beam/srp.hpp"
#include "earshot/beam/tdoa.hpp"
#include "earshot/detect/activity.hpp"
#include "earshot/filter/noise_cross_spectra.hpp"
#include "earshot/pipeline/pipeline.hpp"
#include "earshot/reduce/sector_maps.hpp"
#include "earshot/reduce/two_step_average.hpp"
#include "support.hpp"

using namespace earshot;

TEST(grid, icosphere_point_counts_and_unit_norm) {
  for (int depth = 0; depth <= 4; ++depth) {
    const auto d = icosphere_directions(depth);
    EXPECT_EQ(d.size(), static_cast<std::size_t>(10 * (1 << (2 * depth)) + 2)) << "depth " << depth;
    for (const auto& v : d) ASSERT_NEAR(norm(v), 1.0, 1e-12);
  }
}

TEST(grid, points_are_distinct_and_evenly_spread) {
  const auto d = icosphere_directions(4);
  // Nearest-neighbour angles of a depth-4 icosphere lie between about 3.5 and 5 degrees; the centroid is 0.
  vec3 mean{};
  double min_nn = 180, max_nn = 0;
  for (std::size_t i = 0; i < d.size(); i += 7) {
    double nn = 180;
    for (std::size_t j = 0; j < d.size(); ++j)
      if (j != i) nn = std::min(nn, angle_between_deg(d[i], d[j]));
    min_nn = std::min(min_nn, nn);
    max_nn = std::max(max_nn, nn);
  }
  for (const auto& v : d) mean = mean + v;
  EXPECT_LT(norm(mean) / d.size(), 1e-12);
  EXPECT_GT(min_nn, 3.0);
  EXPECT_LT(max_nn, 5.5);
}

TEST(grid, spheres_share_directions) {
  sphere_grid g({0.5, 2.0}, 2);
  ASSERT_EQ(g.num_points(), 2u * 162u);
  for (std::size_t k = 0; k < g.points_per_sphere(); ++k) {
    EXPECT_NEAR(norm(g.points()[k]), 0.5, 1e-12);
    EXPECT_NEAR(norm(g.points()[g.points_per_sphere() + k]), 2.0, 1e-12);
    EXPECT_LT(angle_between_deg(g.points()[k], g.points()[g.points_per_sphere() + k]), 1e-9);
  }
  EXPECT_EQ(g.sphere_of(200), 1u);
  EXPECT_EQ(g.direction_of(200), 200u - 162u);
}

TEST(tdoa, pairs_and_known_geometry) {
  const auto pairs = mic_pairs(4);
  ASSERT_EQ(pairs.size(), 6u);
  EXPECT_EQ(pairs[0], std::make_pair(0, 1));
  EXPECT_EQ(pairs[5], std::make_pair(2, 3));
  // Two microphones 0.2 m apart on x; a point 1 m ahead on x: tau_01 = (0.9 - 1.1) / c * fs.
  sphere_grid g({1.0}, 0);
  const std::vector<vec3> mics = {{0.1, 0, 0}, {-0.1, 0, 0}};
  tdoa_table t(g, mics, 343.0, 48000.0);
  for (std::size_t p = 0; p < g.num_points(); ++p) {
    const vec3 pt = g.points()[p];
    const double expected = (norm(pt - mics[0]) - norm(pt - mics[1])) / 343.0 * 48000.0;
    EXPECT_NEAR(t.at(p, 0), expected, 1e-4);
  }
  EXPECT_NEAR(t.physical_max(), 0.2 / 343.0 * 48000.0, 1e-9);
  EXPECT_LE(t.max_abs(), t.physical_max() + 1e-9);
}

namespace {
/// One frame's band-filtered spectra (no noise reducer).
spectra band_spectra(const settings& s, const audio_frame& f) {
  stft st(s.num_channels, s.frame_samples);
  band_filter bf(s);
  spectra sp(s.num_channels, s.frame_samples / 2 + 1);
  st.process(f, sp);
  bf.process(sp);
  return sp;
}
}  // namespace

TEST(tdoa, the_table_and_the_per_frame_code_share_one_delay_model) {
  settings s = test::config("roman.conf");
  s.noise_reduction = false;
  const sphere_grid g(s.radii_m, 2);
  const delay_model model(s);
  const tdoa_table t(g, model);
  ASSERT_EQ(model.num_mics(), static_cast<std::size_t>(s.num_channels));
  EXPECT_EQ(t.model().samples_per_m(), model.samples_per_m());
  double d[delay_model::max_mics];
  for (std::size_t p = 0; p < g.num_points(); p += 13) {
    model.delays(g.points()[p], d);
    for (std::size_t q = 0; q < t.num_pairs(); ++q) {
      const auto [i, j] = t.pairs()[q];
      EXPECT_EQ(t.at(p, q), static_cast<float>(d[i] - d[j]));
    }
  }
  // energy_at (between grid points, for the refinement) reads the map's value at a grid point.
  const std::size_t idx = 1 * g.points_per_sphere() + 40;
  const spectra sp = band_spectra(s, test::point_source_frame(s, g.points()[idx], 3, 30.0));
  energy_map m(g.num_points());
  srp_frequency b(s, t);
  b.process(sp, m);
  for (std::size_t p : {idx, std::size_t{5}, g.num_points() - 1})
    EXPECT_NEAR(b.energy_at(g.points()[p]), m.values[p], 1e-5f);
  // energies_at (four at a time, for the refinement's patches) gives energy_at's values bit for bit, also off the
  // grid and for a count that is not a multiple of four.
  std::vector<vec3> pts;
  for (std::size_t p = 0; p < 27; ++p) pts.push_back((0.9 + 0.01 * static_cast<double>(p)) * g.points()[(p * 97) % g.num_points()]);
  std::vector<float> e(pts.size(), -1.0f);
  b.energies_at(pts.data(), static_cast<int>(pts.size()), e.data());
  float largest = 0.0f;
  for (std::size_t p = 0; p < pts.size(); ++p) {
    EXPECT_EQ(e[p], b.energy_at(pts[p])) << p;
    largest = std::max(largest, e[p]);
  }
  EXPECT_GT(largest, 0.0f);
}

TEST(noise_cross_spectra, learns_where_noise_only_and_removes_a_steady_cross_spectrum) {
  settings s = test::config("roman.conf");
  const auto pairs = mic_pairs(s.num_channels);
  noise_cross_spectra n(s, pairs);
  const bin_range band = n.band();
  const int bins = s.frame_samples / 2 + 1, k = band.first + 3;
  const auto b = static_cast<std::size_t>(k - band.first);
  std::vector<float> mag(static_cast<std::size_t>(s.num_channels) * bins, 2.0f), presence(bins, 1.0f);
  const cfloat steady(3.0f, -2.0f);  // |X_i X_j*| = |steady| with |X| = sqrt(|steady|)
  std::fill(mag.begin(), mag.end(), std::sqrt(std::abs(steady)));
  // Bins with a source present are not learnt.
  n.begin_frame(presence.data(), mag.data(), bins);
  cfloat c = steady;
  n.pair(0).clean(b, c);
  EXPECT_EQ(n.at(0, k), cfloat(0.0f, 0.0f));
  EXPECT_EQ(c, steady);
  // Noise only for 10 s (five time constants): the estimate converges on the steady cross-spectrum, and nearly all
  // of it is removed.
  std::fill(presence.begin(), presence.end(), 0.0f);
  noise_cross_spectra::removal r{};
  for (int frame = 0; frame < 200; ++frame) {
    n.begin_frame(presence.data(), mag.data(), bins);
    c = steady;
    r = n.pair(0).clean(b, c);
  }
  EXPECT_LT(std::abs(n.at(0, k) - steady), 0.01f * std::abs(steady));
  EXPECT_GT(r.keep, 0.95f);
  EXPECT_NEAR(r.learnt_abs, std::abs(steady), 0.01f * std::abs(steady));
  EXPECT_LT(std::abs(c), 0.05f * std::abs(steady));
  EXPECT_EQ(n.at(0, band.last + 1), cfloat(0.0f, 0.0f));
}

namespace {
energy_map beam(const settings& s, const audio_frame& f, const sphere_grid& g, const tdoa_table& t) {
  const spectra sp = band_spectra(s, f);
  energy_map m(g.num_points());
  if (s.domain == beam_domain::time) {
    srp_time b(s, g);
    b.process(sp, m);
  } else {
    srp_frequency b(s, t);
    b.process(sp, m);
  }
  return m;
}
}  // namespace

TEST(srp, peak_is_the_source_grid_point_on_every_sphere) {
  settings s = test::config("roman.conf");
  s.noise_reduction = false;  // the beamformer alone: its spectra here carry no noise reducer's weights
  const sphere_grid g(s.radii_m, s.recursion_depth);
  const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  int hits = 0, trials = 0;
  for (std::size_t sphere = 0; sphere < g.num_spheres(); ++sphere)
    for (std::size_t k : {17u, 400u, 1234u, 2000u}) {
      const std::size_t idx = sphere * g.points_per_sphere() + k;
      const auto m = beam(s, test::point_source_frame(s, g.points()[idx], 10 + idx, 40.0), g, t);
      const auto pk = find_peak(m);
      ++trials;
      hits += pk.index == idx;
      EXPECT_LT(angle_between_deg(g.points()[pk.index], g.points()[idx]), 1e-6) << "sphere " << sphere << " k " << k;
      EXPECT_GT(pk.energy, 0.9f);  // PHAT, 40 dB SNR: nearly perfect coherence
      EXPECT_LE(pk.energy, 1.0f + 1e-4f);
    }
  // The right sphere is found on most near spheres and all far ones (0.35/0.65/0.95 m are a few samples apart).
  EXPECT_GE(hits, trials - 2);
}

TEST(srp, energy_is_bounded_and_noise_sigma_matches_uncorrelated_noise) {
  settings s = test::config("roman.conf");
  const sphere_grid g(s.radii_m, 3);
  const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  std::mt19937_64 rng(5);
  std::normal_distribution<float> normal;
  // Across many frames of independent noise, the standard deviation of one point's energy is what noise_sigma
  // predicts (within 30%: the window's bin correlation is an approximation).
  std::vector<double> values;
  double sigma = 0;
  for (int trial = 0; trial < 60; ++trial) {
    audio_frame f(s.num_channels, s.frame_samples);
    for (auto& v : f.samples) v = normal(rng);
    const auto m = beam(s, f, g, t);
    values.push_back(m.values[100]);
    sigma = m.noise_sigma;
    for (float e : m.values) ASSERT_TRUE(std::isfinite(e));
  }
  double mean = 0, var = 0;
  for (double v : values) mean += v;
  mean /= values.size();
  for (double v : values) var += (v - mean) * (v - mean);
  const double sd = std::sqrt(var / (values.size() - 1));
  EXPECT_NEAR(sd / sigma, 1.0, 0.3);
}

TEST(srp, silent_frame_gives_zero_map_without_nan) {
  const settings s = test::config("roman.conf");
  const sphere_grid g(s.radii_m, 2);
  const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  audio_frame f(s.num_channels, s.frame_samples);
  const auto m = beam(s, f, g, t);
  for (float e : m.values) EXPECT_EQ(e, 0.0f);
  EXPECT_EQ(m.noise_sigma, 0.0f);
}

TEST(srp, time_domain_reference_agrees_with_frequency_domain) {
  for (auto w : {weighting_kind::none, weighting_kind::phat}) {
    settings s = test::config("roman.conf");
    s.weighting = w;
    s.recursion_depth = 3;
    s.radii_m = {0.65, 2.0};
    const sphere_grid g(s.radii_m, s.recursion_depth);
    const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
    for (std::uint64_t seed : {1u, 2u, 3u}) {
      const vec3 src = from_spherical_deg(40.0 * seed - 70.0, 10.0 * seed - 15.0, 1.5);
      const auto f = test::point_source_frame(s, src, seed, 20.0);
      const auto fd = beam(s, f, g, t);
      settings st = s;
      st.domain = beam_domain::time;
      const auto td = beam(st, f, g, t);
      EXPECT_EQ(find_peak(fd).index, find_peak(td).index) << "seed " << seed;
      EXPECT_GT(test::correlation(fd.values, td.values), 0.98) << "seed " << seed;
      EXPECT_LT(angle_between_deg(g.points()[find_peak(fd).index], src), 8.0);
    }
  }
}

TEST(srp, nearest_direction_is_found_off_grid) {
  const settings s = test::config("roman.conf");
  const sphere_grid g(s.radii_m, s.recursion_depth);
  const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> az(-180, 180), el(-40, 60), dist(1, 4);
  std::vector<double> errors;
  for (int i = 0; i < 20; ++i) {
    const vec3 src = from_spherical_deg(az(rng), el(rng), dist(rng));
    const auto m = beam(s, test::point_source_frame(s, src, 1000 + i, 30.0), g, t);
    errors.push_back(angle_between_deg(g.points()[find_peak(m).index], src));
  }
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 2.5);
  EXPECT_LT(errors.back(), 5.0);
}

namespace {
// The k largest values of a map, largest first (ties: lower index first), as find_peak would rank them.
std::vector<std::pair<float, std::size_t>> top_of(const energy_map& m, std::size_t k) {
  std::vector<std::pair<float, std::size_t>> v;
  for (std::size_t p = 0; p < m.values.size(); ++p) v.emplace_back(m.values[p], p);
  std::partial_sort(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end(), [](const auto& a, const auto& b) {
    return a.first > b.first || (a.first == b.first && a.second < b.second);
  });
  v.resize(k);
  return v;
}
}  // namespace

TEST(lag_search, cells_cover_the_grid_and_single_points_match_the_map) {
  settings s = test::config("roman.conf");
  const sphere_grid g(s.radii_m, s.recursion_depth);
  const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  srp_frequency b(s, t);
  EXPECT_EQ(b.search().num_points(), g.num_points());
  EXPECT_EQ(b.search().num_cells(), g.num_spheres() * 162u);  // depth 4: cells of the depth-2 icosphere
  const spectra sp = band_spectra(s, test::point_source_frame(s, from_spherical_deg(35, 12, 1.7), 3, 20.0));
  energy_map m(g.num_points());
  b.process(sp, m);
  for (std::size_t p = 0; p < g.num_points(); p += 37) ASSERT_EQ(b.grid_energy(p), m.values[p]) << p;  // bit for bit
}

TEST(lag_search, finds_the_whole_maps_maxima_exactly_on_source_frames) {
  settings s = test::config("roman.conf");
  const sphere_grid g(s.radii_m, s.recursion_depth);
  const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  srp_frequency b(s, t);
  int exact = 0, trials = 0;
  for (int i = 0; i < 12; ++i) {
    const vec3 src = from_spherical_deg(-170.0 + 29.0 * i, -40.0 + 9.0 * i, 0.5 + 0.4 * i);
    // SNR from 30 dB down to 0 dB: strong and weak sources.
    const spectra sp =
        band_spectra(s, test::point_source_frame(s, src, 50 + static_cast<std::uint64_t>(i), 30.0 - 2.5 * i));
    energy_map m(g.num_points());
    b.process(sp, m);
    const auto want = top_of(m, 5);
    peak_result got[5];
    ASSERT_EQ(b.best(5, got), 5);
    ++trials;
    exact += b.search().last_exact();
    if (!b.search().last_exact()) continue;
    for (int k = 0; k < 5; ++k) {
      EXPECT_EQ(got[k].index, want[static_cast<std::size_t>(k)].second) << "source " << i << " rank " << k;
      EXPECT_EQ(got[k].energy, want[static_cast<std::size_t>(k)].first) << "source " << i << " rank " << k;
    }
    EXPECT_LT(b.search().last_cells(), 64);
  }
  EXPECT_EQ(exact, trials);  // a source's bounds prune: the search never settles
}

TEST(lag_search, noise_frames_settle_for_a_near_maximum_within_the_cell_budget) {
  settings s = test::config("roman.conf");
  const sphere_grid g(s.radii_m, s.recursion_depth);
  const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  srp_frequency b(s, t);
  std::mt19937_64 rng(9);
  std::normal_distribution<float> normal;
  double ratio_sum = 0;
  for (int trial = 0; trial < 10; ++trial) {
    audio_frame f(s.num_channels, s.frame_samples);
    for (auto& v : f.samples) v = normal(rng);
    energy_map m(g.num_points());
    b.process(band_spectra(s, f), m);
    const peak_result full = find_peak(m);
    peak_result got;
    ASSERT_EQ(b.best(1, &got), 1);
    EXPECT_LE(b.search().last_cells(), 64);
    EXPECT_LE(got.energy, full.energy);  // never above the true maximum
    EXPECT_EQ(got.energy, m.values[got.index]);
    ratio_sum += got.energy / full.energy;
  }
  EXPECT_GT(ratio_sum / 10, 0.8);  // close to it: the most promising cells hold most of the largest values
}

TEST(lag_search, equal_bounds_take_the_lower_cells_first) {
  // A silent frame: every bound and energy is 0, so the cells' order is decided by their indices alone; taking
  // the lower ones first gives the whole map's ranking (ties: lower point first), the points 0.. of the first cells.
  settings s = test::config("roman.conf");
  const sphere_grid g(s.radii_m, s.recursion_depth);
  const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  srp_frequency b(s, t);
  energy_map m(g.num_points());
  b.process(band_spectra(s, audio_frame(s.num_channels, s.frame_samples)), m);
  const auto want = top_of(m, 5);
  peak_result got[5];
  ASSERT_EQ(b.best(5, got), 5);
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(got[k].index, want[static_cast<std::size_t>(k)].second) << k;
    EXPECT_EQ(got[k].index, static_cast<std::size_t>(k));
    EXPECT_EQ(got[k].energy, 0.0f);
  }
}

TEST(lag_search, two_step_average_from_correlations_equals_the_map_path) {
  settings s = test::config("roman.conf");
  s.average_frames = 4;
  const sphere_grid g(s.radii_m, s.recursion_depth);
  const tdoa_table t(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  srp_frequency b(s, t);
  two_step_average by_map(s, g), by_lags(s, g, t.num_pairs() * static_cast<std::size_t>(b.layout().row));
  const vec3 src = from_spherical_deg(-75, 20, 2.0);
  for (int f = 0; f < 9; ++f) {
    energy_map m(g.num_points());
    b.process(band_spectra(s, test::point_source_frame(s, src, 70 + static_cast<std::uint64_t>(f), 10.0)), m);
    bool has_a = false, has_b = false;
    vec3 a{}, c{};
    const vec3 strongest = g.points()[find_peak(m).index];
    by_map.process(m, strongest, activity_result{true, 1.0f, 10.0f, 0.0f}, has_a, a);
    by_lags.process(b.frame_rows(), b.frame_scale(), b.search(), strongest, activity_result{true, 1.0f, 10.0f, 0.0f}, has_b, c);
    ASSERT_EQ(has_a, has_b) << f;
    ASSERT_EQ(has_a, f >= 3);
    if (has_a) {
      EXPECT_LT(norm(a - c), 1e-4 * norm(a)) << f;  // float round-off of the sums' order only
      EXPECT_LT(angle_between_deg(c, src), 3.0);
    }
  }
}

TEST(pipeline, maps_are_computed_when_asked_for_and_outputs_do_not_depend_on_it) {
  const settings s = test::config("roman.conf");
  pipeline lazy(s), eager(s);
  eager.keep_maps(true);
  EXPECT_FALSE(lazy.maps_on());
  EXPECT_TRUE(eager.maps_on());
  frame_result rl, re;
  for (int f = 0; f < 6; ++f) {
    const audio_frame in =
        test::point_source_frame(s, from_spherical_deg(120, -5, 1.3), 90 + static_cast<std::uint64_t>(f), 15.0);
    lazy.process(in, rl);
    eager.process(in, re);
    EXPECT_EQ(rl.peak_index, re.peak_index);
    EXPECT_EQ(rl.peak_energy, re.peak_energy);
    EXPECT_EQ(rl.refined.azimuth_deg, re.refined.azimuth_deg);
    EXPECT_EQ(rl.estimate.azimuth_deg, re.estimate.azimuth_deg);
    EXPECT_EQ(rl.potential.count, re.potential.count);
  }
  EXPECT_FALSE(lazy.maps_on());  // nobody asked
  // The first ask computes this frame's map (not touched by the potential-source search) and turns them on.
  const energy_map& m = lazy.energies();
  EXPECT_TRUE(lazy.maps_on());
  EXPECT_EQ(find_peak(m).index, rl.grid_max_index);
  EXPECT_EQ(m.values, eager.energies().values);
}
