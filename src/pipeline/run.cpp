// SPDX-License-Identifier: MIT
#include "earshot/pipeline/run.hpp"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <thread>

namespace earshot {

double process_cpu_seconds() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

run_summary run_file(const settings& s, const std::string& input, line_writer& out, const run_options& opt) {
  const double cpu0 = process_cpu_seconds();
  const auto wall0 = std::chrono::steady_clock::now();
  file_source source(input, s, opt.resample);
  pipeline pipe(s);
  audio_frame frame(s.num_channels, s.frame_samples);
  frame_result result;
  run_summary sum;
  const double hop_s = s.hop_samples / s.sample_rate_hz;
  const auto total_frames = static_cast<std::int64_t>(source.duration_s() / hop_s) + 1;
  while (source.next(frame)) {
    if (opt.stop && opt.stop->load()) {
      sum.interrupted = true;
      break;
    }
    pipe.process(frame, result);
    out.write(frame_json(result, opt.sector_maps ? &pipe.sectors() : nullptr));
    ++sum.frames;
    if (opt.on_frame) opt.on_frame(result, pipe);
    if (opt.realtime) {
      const auto due = wall0 + std::chrono::duration<double>(static_cast<double>(sum.frames) * hop_s);
      std::this_thread::sleep_until(std::chrono::time_point_cast<std::chrono::steady_clock::duration>(due));
    }
    if (opt.progress && sum.frames % 20 == 0)
      std::fprintf(stderr, "\r%lld/%lld frames", static_cast<long long>(sum.frames), static_cast<long long>(total_frames));
  }
  if (opt.progress) std::fprintf(stderr, "\r%lld frames done      \n", static_cast<long long>(sum.frames));
  sum.counters = source.counters();
  sum.audio_s = static_cast<double>(sum.counters.samples_read) / s.sample_rate_hz;
  sum.cpu_s = process_cpu_seconds() - cpu0;
  sum.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  nlohmann::json stats = {{"type", "stats"},
                          {"frames", sum.frames},
                          {"samples", sum.counters.samples_read},
                          {"dropped_samples", 0},
                          {"xruns", 0},
                          {"nan_samples_zeroed", sum.counters.nan_zeroed},
                          {"clipped_samples", sum.counters.clipped},
                          {"padded_frames", sum.counters.padded_frames},
                          {"audio_seconds", round_to(sum.audio_s, 1e-4)},
                          {"cpu_seconds", round_to(sum.cpu_s, 1e-4)},
                          {"wall_seconds", round_to(sum.wall_s, 1e-4)},
                          {"cpu_per_audio_second", sum.audio_s > 0 ? round_to(sum.cpu_s / sum.audio_s, 1e-5) : 0.0},
                          {"realtime_factor", sum.wall_s > 0 ? round_to(sum.audio_s / sum.wall_s, 1e-2) : 0.0}};
  nlohmann::json stage_ms = nlohmann::json::object();
  for (std::size_t i = 0; i < pipe.stage_seconds().size(); ++i)
    stage_ms[stage_name(static_cast<stage>(i))] =
        sum.frames > 0 ? round_to(1e3 * pipe.stage_seconds()[i] / static_cast<double>(sum.frames), 1e-4) : 0.0;
  stats["stage_ms_per_frame"] = std::move(stage_ms);
  if (opt.on_stats) opt.on_stats(stats);
  out.write(stats);
  sum.stats = stats;
  out.write({{"type", "end"},
             {"frames", sum.frames},
             {"reason", sum.interrupted ? "interrupted" : "end_of_input"},
             {"hop_s", round_to(hop_s, 1e-6)},
             {"frame_s", round_to(s.frame_samples / s.sample_rate_hz, 1e-6)},
             {"average_n", s.average_frames}});
  out.flush();
  return sum;
}

}  // namespace earshot
