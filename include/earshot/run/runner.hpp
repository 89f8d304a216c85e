// SPDX-License-Identifier: MIT
// The run layer: the one loop of every run. A runner builds the pipeline once (pipeline/pipeline.hpp); run()
// pulls frames from a frame source (a file, a live JACK client: capture/frame_source.hpp), runs the pipeline on
// each, turns the result into its frame line once and hands it to every sink (run/sink.hpp); then a stats line
// (the source's counters, CPU and wall time, the time per stage, each sink's counters) and an end line. Live
// sources also get a stats line when they start and every stats_interval_s. On *stop (SIGINT/SIGTERM) the source
// stops taking input, what it already holds becomes frames, and the run ends with its stats and end lines.
// Not real-time code: the processing thread.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "earshot/capture/frame_source.hpp"
#include "earshot/pipeline/pipeline.hpp"
#include "earshot/run/sink.hpp"

namespace earshot {

struct run_options {
  bool sector_maps = false;       ///< frame lines carry the sector maps
  bool realtime = false;          ///< pace a file at the speed of its audio (live sources pace themselves)
  double stats_interval_s = 1.0;  ///< live sources: a stats line this often
  int test_slow_ms = 0;           ///< test hook: sleep this long after each frame, so a live source's ring overflows
  const std::atomic<bool>* stop = nullptr;
};

struct run_summary {
  std::int64_t frames = 0;
  double audio_s = 0, cpu_s = 0, wall_s = 0;
  bool interrupted = false;
  std::string end_reason;   ///< the end line's: "end_of_input", "interrupted", "server_shutdown", "input_error"
  std::string end_message;  ///< the end line's message (reason "input_error"), else empty
  nlohmann::json stats;     ///< the last stats line
};

class runner {
 public:
  explicit runner(const settings& s);
  const pipeline& pipe() const noexcept { return pipe_; }
  /// Sinks get every line in the order they were added; they must outlive run().
  void add_sink(frame_sink& sink) { sinks_.push_back(&sink); }
  run_summary run(frame_source& source, const run_options& opt);

 private:
  nlohmann::json stats_line(const frame_source& source, bool final, std::int64_t frames, double cpu0,
                            std::chrono::steady_clock::time_point wall0) const;
  void emit(const nlohmann::json& j);

  settings settings_;
  double created_cpu_s_;
  std::chrono::steady_clock::time_point created_;
  pipeline pipe_;
  std::vector<frame_sink*> sinks_;
};

/// A file run writing JSON Lines to `output` ("-": standard output), nothing else: the eval suite and tests.
run_summary run_file(const settings& s, const std::string& input, const std::string& output,
                     const run_options& opt = {});

/// CPU seconds used by this process so far.
double process_cpu_seconds() noexcept;

}  // namespace earshot
