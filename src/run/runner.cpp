// SPDX-License-Identifier: MIT
#include "earshot/run/runner.hpp"

#include <ctime>
#include <thread>

#include "earshot/capture/file_source.hpp"
#include "earshot/io/json_lines.hpp"
#include "earshot/run/json_lines_sink.hpp"

namespace earshot {

double process_cpu_seconds() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

runner::runner(const settings& s)
    : settings_(s), created_cpu_s_(process_cpu_seconds()), created_(std::chrono::steady_clock::now()), pipe_(s) {}

void runner::emit(const nlohmann::json& j) {
  const std::string text = json_line_text(j);
  for (frame_sink* k : sinks_) k->line(output_line{j, text});
}

nlohmann::json runner::stats_line(const frame_source& source, bool final, std::int64_t frames, double cpu0,
                                  std::chrono::steady_clock::time_point wall0) const {
  const double audio_s = source.audio_seconds();
  const double cpu_s = process_cpu_seconds() - cpu0;
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  nlohmann::json j = {{"type", "stats"}, {"frames", frames}};
  if (source.live()) j["final"] = final;
  // Which half of space a flat or straight array's positions are in (core/fold.hpp): "none" for a 3-D array.
  const ambiguity_fold& fold = pipe_.fold();
  j["array_shape"] = shape_name(fold.shape());
  j["hemisphere"] = fold.assumed();
  source.add_stats(j);
  j["audio_seconds"] = round_to(audio_s, 1e-4);
  j["cpu_seconds"] = round_to(cpu_s, 1e-4);
  j["wall_seconds"] = round_to(wall_s, 1e-4);
  j["cpu_per_audio_second"] = audio_s > 0 ? round_to(cpu_s / audio_s, 1e-5) : 0.0;
  if (!source.live()) j["realtime_factor"] = wall_s > 0 ? round_to(audio_s / wall_s, 1e-2) : 0.0;
  nlohmann::json stage_ms = nlohmann::json::object();
  for (std::size_t i = 0; i < pipe_.stage_seconds().size(); ++i)
    stage_ms[stage_name(static_cast<stage>(i))] =
        frames > 0 ? round_to(1e3 * pipe_.stage_seconds()[i] / static_cast<double>(frames), 1e-4) : 0.0;
  j["stage_ms_per_frame"] = std::move(stage_ms);
  return j;
}

run_summary runner::run(frame_source& source, const run_options& opt) {
  using clock = std::chrono::steady_clock;
  const bool live = source.live();
  // A file's figures cover the whole run, building the pipeline included; a live run's start with its input.
  double cpu0 = live ? process_cpu_seconds() : created_cpu_s_;
  clock::time_point wall0 = live ? clock::now() : created_;
  const clock::time_point paced_from = clock::now();
  const double hop_s = settings_.hop_samples / settings_.sample_rate_hz;
  const auto stats_every =
      std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(opt.stats_interval_s));

  const run_context context{settings_, pipe_, live};
  for (frame_sink* k : sinks_) k->start(context);
  audio_frame frame(settings_.num_channels, settings_.frame_samples);
  frame_result result;
  run_summary sum;
  bool stopping = false, started = !live;
  clock::time_point next_stats{};
  auto write_stats = [&](bool final) {
    nlohmann::json j = stats_line(source, final, sum.frames, cpu0, wall0);
    for (frame_sink* k : sinks_) k->add_stats(j, final);
    emit(j);
    sum.stats = std::move(j);
  };

  while (true) {
    if (!stopping && opt.stop != nullptr && opt.stop->load()) {
      sum.interrupted = true;
      stopping = true;
      source.stop();
    }
    if (!started && source.started()) {  // a live input begins: its clock, and a first stats line for others
      started = true;
      wall0 = clock::now();
      write_stats(false);
      next_stats = wall0 + stats_every;
    }
    const frame_source::status st = source.next(frame);
    if (st == frame_source::status::end) break;
    if (st == frame_source::status::frame) {
      pipe_.process(frame, result);
      for (frame_sink* k : sinks_) k->annotate(result, pipe_);
      const nlohmann::json j = frame_json(result, opt.sector_maps ? &pipe_.sectors() : nullptr,
                                          settings_.has_pose ? &settings_.array_pose : nullptr);
      const std::string text = json_line_text(j);
      const frame_record record{result, pipe_, j, text};
      for (frame_sink* k : sinks_) k->frame(record);
      source.frame_done();
      ++sum.frames;
      if (opt.test_slow_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(opt.test_slow_ms));
      if (opt.realtime && !live)
        std::this_thread::sleep_until(std::chrono::time_point_cast<clock::duration>(
            paced_from + std::chrono::duration<double>(static_cast<double>(sum.frames) * hop_s)));
    }
    if (live && started && !stopping && clock::now() >= next_stats) {
      write_stats(false);
      next_stats += stats_every;
      if (next_stats < clock::now()) next_stats = clock::now();
    }
    if (st == frame_source::status::idle) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }

  write_stats(true);
  const char* reason = source.end_reason();
  sum.end_reason = reason != nullptr ? reason : "interrupted";
  nlohmann::json end = {{"type", "end"},
                        {"frames", sum.frames},
                        {"reason", sum.end_reason},
                        {"hop_s", round_to(hop_s, 1e-6)},
                        {"frame_s", round_to(settings_.frame_samples / settings_.sample_rate_hz, 1e-6)},
                        {"average_n", settings_.average_frames}};
  sum.end_message = source.end_message();
  if (!sum.end_message.empty()) end["message"] = sum.end_message;
  for (frame_sink* k : sinks_) k->add_end(end);
  emit(end);
  sum.audio_s = source.audio_seconds();
  sum.cpu_s = process_cpu_seconds() - cpu0;
  sum.wall_s = std::chrono::duration<double>(clock::now() - wall0).count();
  return sum;
}

run_summary run_file(const settings& s, const std::string& input, const std::string& output, const run_options& opt) {
  file_source source(input, s, false);
  runner r(s);
  json_lines_sink out(output);
  r.add_sink(out);
  return r.run(source, opt);
}

}  // namespace earshot
