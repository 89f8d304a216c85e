// SPDX-License-Identifier: MIT
// Runs a file through the pipeline and writes JSON Lines: a frame line per hop, then a stats line and an end
// line. Shared by `earshot run --input`, `earshot demo` and the tests. Stops early, writing every computed line
// whole and then stats and end, when *stop becomes true (SIGINT/SIGTERM). Not real-time code.
#pragma once

#include <atomic>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "earshot/capture/file_source.hpp"
#include "earshot/io/json_lines.hpp"
#include "earshot/pipeline/pipeline.hpp"

namespace earshot {

struct run_options {
  bool sector_maps = false;
  bool resample = false;
  bool realtime = false;  ///< pace frames at the speed of the audio
  bool progress = false;  ///< progress on stderr
  const std::atomic<bool>* stop = nullptr;
  /// Called after each frame (e.g. the demo's terminal view).
  std::function<void(const frame_result&, const pipeline&)> on_frame;
  /// Called with the stats line before it is written (e.g. the network server adds its drop counters).
  std::function<void(nlohmann::json& stats)> on_stats;
};

struct run_summary {
  std::int64_t frames = 0;
  double audio_s = 0, cpu_s = 0, wall_s = 0;
  input_counters counters;
  bool interrupted = false;
  nlohmann::json stats;  ///< the stats line written
};

run_summary run_file(const settings& s, const std::string& input, line_writer& out, const run_options& opt);

/// CPU seconds used by this process so far.
double process_cpu_seconds() noexcept;

}  // namespace earshot
