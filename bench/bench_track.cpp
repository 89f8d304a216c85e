// SPDX-License-Identifier: MIT
// Per-frame cost of the tracker stage for the paper's configuration (configs/roman.conf): the particle filter with
// 4 tracked sources and 4 potential sources per frame (the target: within 0.5 ms per frame on one core),
// at the default particle count and at others for scale; the same with nothing observed; and the potential-source
// search (3 suppressions, map recomputations and refinements). Run: build/earshot_bench --benchmark_filter=track
// (numbers go to docs/BENCHMARKS.md, "Tracker"); and the whole pipeline on a frame with two sources, tracks and
// potential sources included.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "earshot/beam/potential.hpp"
#include "earshot/beam/srp.hpp"
#include "earshot/pipeline/pipeline.hpp"
#include "earshot/track/tracker.hpp"

using namespace earshot;

namespace {

settings roman_conf() { return load_settings(std::string(EARSHOT_SOURCE_DIR) + "/configs/roman.conf"); }

const vec3 sources_aed[4] = {{40, 10, 1.5}, {-30, 0, 2.0}, {130, 20, 1.0}, {-120, -10, 3.0}};

/// Four sources seen every frame with 1.5 degrees of noise, the louder one first.
class four_sources {
 public:
  potential_set next() {
    potential_set ps;
    for (int k = 0; k < 4; ++k) {
      const vec3& a = sources_aed[(k + frame_) % 4];
      potential_source& p = ps.items[static_cast<std::size_t>(ps.count++)];
      p.position = from_spherical_deg(a.x + noise_(rng_), a.y + noise_(rng_), a.z);
      p.probability = k == 0 ? 0.99f : 0.9f;
      p.novelty = k == 0 ? 1.0f : 0.7f;
    }
    ++frame_;
    return ps;
  }

 private:
  std::mt19937_64 rng_{5};
  std::normal_distribution<double> noise_{0.0, 1.5};
  int frame_ = 0;
};

void BM_tracker_4_sources(benchmark::State& st) {
  settings s = roman_conf();
  if (st.range(0) > 0) s.tracker.particles = static_cast<int>(st.range(0));
  tracker tr(s);
  four_sources src;
  track_set out;
  for (int f = 0; f < 50; ++f) tr.process(src.next(), out);  // four confirmed tracks
  if (out.count != 4) st.SkipWithError("expected 4 tracks after warm-up");
  std::vector<potential_set> frames;
  for (int f = 0; f < 64; ++f) frames.push_back(src.next());
  std::size_t i = 0;
  for (auto _ : st) {
    tr.process(frames[i++ % frames.size()], out);
    benchmark::DoNotOptimize(out.items[0].position.position.x);
  }
  st.counters["particles"] = tr.num_particles();
  st.counters["tracks"] = out.count;
}
BENCHMARK(BM_tracker_4_sources)->Arg(0)->Arg(250)->Arg(1000)->Unit(benchmark::kMicrosecond);

void BM_tracker_4_sources_unobserved(benchmark::State& st) {
  const settings s = roman_conf();
  tracker tr(s);
  four_sources src;
  track_set out;
  for (int f = 0; f < 50; ++f) tr.process(src.next(), out);
  const potential_set none;
  // Each timed frame: one unobserved frame, then the tracks are refreshed (not timed) so they stay alive.
  for (auto _ : st) {
    tr.process(none, out);
    st.PauseTiming();
    tr.process(src.next(), out);
    st.ResumeTiming();
  }
  st.counters["tracks"] = out.count;
}
BENCHMARK(BM_tracker_4_sources_unobserved)->Unit(benchmark::kMicrosecond);

/// One frame of two white-noise point sources (integer-sample delays, 1/r) and a little sensor noise.
audio_frame two_source_frame(const settings& s, std::uint32_t seed) {
  audio_frame f(s.num_channels, s.frame_samples);
  const auto mics = s.mics_array_frame();
  const vec3 src[2] = {from_spherical_deg(40, 10, 1.5), from_spherical_deg(-60, 0, 2.0)};
  std::mt19937 rng(seed);
  std::normal_distribution<float> n;
  const int pad = 512;
  std::vector<float> sig[2];
  for (auto& v : sig) {
    v.resize(static_cast<std::size_t>(s.frame_samples + pad));
    for (auto& x : v) x = n(rng);
  }
  for (int m = 0; m < s.num_channels; ++m)
    for (int k = 0; k < 2; ++k) {
      const double r = norm(src[k] - mics[static_cast<std::size_t>(m)]);
      const int delay = static_cast<int>(std::lround(r / s.speed_of_sound_m_s * s.sample_rate_hz));
      for (int i = 0; i < s.frame_samples; ++i)
        f.channel(m)[i] += static_cast<float>(sig[k][static_cast<std::size_t>(i + pad - delay)] / r);
    }
  for (auto& v : f.samples) v += 0.05f * n(rng);
  return f;
}

void BM_whole_chain_two_sources(benchmark::State& st) {
  settings s = roman_conf();
  // The same frames over and over would become the activity detector's floor (a steady sound) after a window.
  s.activity_floor_window_s = 1e6;
  pipeline p(s);
  frame_result r;
  std::vector<audio_frame> frames;
  for (std::uint32_t k = 0; k < 8; ++k) frames.push_back(two_source_frame(s, k + 1));
  for (int f = 0; f < 20; ++f) p.process(frames[static_cast<std::size_t>(f) % frames.size()], r);
  std::size_t i = 0;
  for (auto _ : st) {
    p.process(frames[i++ % frames.size()], r);
    benchmark::DoNotOptimize(r.tracks.count);
  }
  st.counters["tracks"] = r.tracks.count;
  st.counters["potential_sources"] = r.potential.count;
}
BENCHMARK(BM_whole_chain_two_sources)->Unit(benchmark::kMicrosecond);

void BM_potential_sources(benchmark::State& st) {
  settings s = roman_conf();
  s.activity_threshold_sigma = 1.0;  // every maximum counts: the search never stops early (its worst case)
  sphere_grid g(s.radii_m, s.recursion_depth);
  tdoa_table tdoa(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  stft t(s.num_channels, s.frame_samples);
  band_filter b(s);
  spectra sp(s.num_channels, s.frame_samples / 2 + 1);
  audio_frame f(s.num_channels, s.frame_samples);
  std::mt19937 rng(1);
  std::normal_distribution<float> n;
  for (auto& v : f.samples) v = n(rng);
  t.process(f, sp);
  b.process(sp);
  srp_frequency srp(s, tdoa);
  energy_map m(g.num_points());
  peak_refiner refiner(s, g);
  potential_finder finder(s, g);
  activity_result act;
  potential_set out;
  for (auto _ : st) {
    st.PauseTiming();
    srp.process(sp, m);  // fresh correlations: the search suppresses them
    const refined_peak first = refiner.refine(srp, find_peak(m).index);
    st.ResumeTiming();
    finder.process(srp, m, first, act, out);
    benchmark::DoNotOptimize(out.items[3].position.x);
  }
  st.counters["potential_sources"] = out.count;
  st.counters["points"] = static_cast<double>(g.num_points());
}
BENCHMARK(BM_potential_sources)->Unit(benchmark::kMicrosecond);

}  // namespace
