// SPDX-License-Identifier: MIT
// Per-frame cost of each stage and of the whole chain for the paper's configuration (configs/roman.conf:
// 6 mics, 48 kHz, 4096-sample frames, 5 x 2562 points, 15 pairs), and in the same run the floor every SRP method
// pays: the six forward FFTs alone. Run: build/earshot_bench (or make bench); it ends with the ratios of the whole
// chain to that floor (docs/BENCHMARKS.md).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <random>
#include <string>

#include "earshot/pipeline/pipeline.hpp"

using namespace earshot;

namespace {

settings roman() { return load_settings(std::string(EARSHOT_SOURCE_DIR) + "/configs/roman.conf"); }

audio_frame noise_frame(const settings& s) {
  audio_frame f(s.num_channels, s.frame_samples);
  std::mt19937 rng(1);
  std::normal_distribution<float> n;
  for (auto& v : f.samples) v = n(rng);
  return f;
}

void BM_forward_ffts_floor(benchmark::State& st) {
  const settings s = roman();
  real_fft fft(static_cast<std::size_t>(s.frame_samples), static_cast<std::size_t>(s.num_channels));
  const audio_frame f = noise_frame(s);
  for (auto _ : st) {
    std::copy(f.samples.begin(), f.samples.end(), fft.input());
    fft.execute();
    benchmark::DoNotOptimize(fft.output()[5]);
  }
}
BENCHMARK(BM_forward_ffts_floor)->Unit(benchmark::kMicrosecond);

/// Benchmarks taking an argument run with filter.noise_reduction off (0) and on (1): the cost of noise reduction
/// (MCRA, reverberation estimate and SNR weight in the filter; the per-pair noise cross-spectrum in the beamformer).
settings roman_nr(const benchmark::State& st) {
  settings s = roman();
  s.noise_reduction = st.range(0) != 0;
  return s;
}

void BM_stft_and_filter(benchmark::State& st) {
  const settings s = roman_nr(st);
  stft t(s.num_channels, s.frame_samples);
  band_filter b(s);
  spectra sp(s.num_channels, s.frame_samples / 2 + 1);
  const audio_frame f = noise_frame(s);
  for (auto _ : st) {
    t.process(f, sp);
    b.process(sp);
    benchmark::DoNotOptimize(sp.bins[7]);
  }
}
BENCHMARK(BM_stft_and_filter)->ArgName("nr")->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_srp_frequency(benchmark::State& st) {
  const settings s = roman_nr(st);
  sphere_grid g(s.radii_m, s.recursion_depth);
  tdoa_table tdoa(g, s.mics_array_frame(), s.speed_of_sound_m_s, s.sample_rate_hz);
  stft t(s.num_channels, s.frame_samples);
  band_filter b(s);
  spectra sp(s.num_channels, s.frame_samples / 2 + 1);
  t.process(noise_frame(s), sp);
  b.process(sp);
  std::fill(sp.presence.begin(), sp.presence.end(), 0.5f);  // the noise cross-spectra are updated every frame
  srp_frequency srp(s, tdoa);
  energy_map m(g.num_points());
  for (auto _ : st) {
    srp.process(sp, m);
    benchmark::DoNotOptimize(m.values[3]);
  }
  st.counters["points"] = static_cast<double>(g.num_points());
}
BENCHMARK(BM_srp_frequency)->ArgName("nr")->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_post(benchmark::State& st) {
  const settings s = roman();
  sphere_grid g(s.radii_m, s.recursion_depth);
  energy_map m(g.num_points());
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(-0.1f, 0.9f);
  for (auto& v : m.values) v = u(rng);
  m.noise_sigma = 0.01f;
  activity_detector act(s);
  two_step_average avg(s, g);
  sector_mapper sec(s, g);
  activity_result ar;
  bool has = false;
  vec3 est;
  for (auto _ : st) {
    const auto pk = find_peak(m);
    act.process(pk.energy, m.noise_sigma, ar);
    avg.process(m, g.points()[pk.index], ar, has, est);
    sec.process(m, ar.probability);
    benchmark::DoNotOptimize(est);
  }
}
BENCHMARK(BM_post)->Unit(benchmark::kMicrosecond);

void BM_whole_chain(benchmark::State& st) {
  const settings s = roman_nr(st);
  pipeline p(s);
  const audio_frame f = noise_frame(s);
  frame_result r;
  for (auto _ : st) {
    p.process(f, r);
    benchmark::DoNotOptimize(r.peak_index);
  }
}
BENCHMARK(BM_whole_chain)->ArgName("nr")->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

/// The same with the whole map and the sector maps computed every frame (what --sector-maps, the viewer and
/// the terminal view ask for: pipeline::keep_maps).
void BM_whole_chain_maps(benchmark::State& st) {
  const settings s = roman();
  pipeline p(s);
  p.keep_maps(true);
  const audio_frame f = noise_frame(s);
  frame_result r;
  for (auto _ : st) {
    p.process(f, r);
    benchmark::DoNotOptimize(r.peak_index);
  }
}
BENCHMARK(BM_whole_chain_maps)->Unit(benchmark::kMicrosecond);

/// Console output as usual, and the CPU time per iteration of every run kept (the median when repeated).
class ratio_reporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      const bool median = r.run_type == Run::RT_Aggregate && r.aggregate_name == "median";
      if (r.run_type == Run::RT_Iteration || median) {
        std::string name = r.run_name.str();
        if (!median && cpu_us.count(name) > 0) continue;  // repetitions: the median below replaces the first
        cpu_us[name] = r.GetAdjustedCPUTime();
      }
    }
  }
  std::map<std::string, double> cpu_us;
};

}  // namespace

// The issue-15 figures, measured in this run: pipeline::process (the defaults: noise reduction on) on a noise
// frame and on frames with two sources, over the six forward FFTs of a frame.
int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  ratio_reporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  const auto& t = reporter.cpu_us;
  const auto floor = t.find("BM_forward_ffts_floor");
  if (floor == t.end() || !(floor->second > 0)) return 0;
  std::printf("\nratios to BM_forward_ffts_floor (%.1f us CPU), same run:\n", floor->second);
  for (const char* name :
       {"BM_whole_chain/nr:1", "BM_whole_chain_two_sources", "BM_whole_chain_maps", "BM_whole_chain/nr:0"}) {
    const auto it = t.find(name);
    if (it != t.end()) std::printf("  %-28s %8.1f us  %5.1fx\n", name, it->second, it->second / floor->second);
  }
  return 0;
}
