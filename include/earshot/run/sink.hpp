// SPDX-License-Identifier: MIT
// Where a run's results go. The runner (run/runner.hpp) turns each frame into its output form once, a
// frame_record (the frame line as a JSON object and as its text), and hands it to every sink in the order they
// were added; the stats and end lines likewise. Sinks: the JSON Lines file (json_lines_sink.hpp), the viewer's
// HTTP streams (server_sink.hpp), the CLI's terminal view and progress; a sink that may be slow (a network
// peer) sits behind a queued_sink (queued_sink.hpp) so that it never holds the pipeline up.
// Adding an output means one new sink and one add_sink() call where the CLI wires the run.
// Sinks are called on the processing thread, never on JACK's real-time thread.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "earshot/config/settings.hpp"
#include "earshot/pipeline/pipeline.hpp"

namespace earshot {

/// One frame's output, valid during the call only.
struct frame_record {
  const frame_result& result;
  const pipeline& pipe;
  const nlohmann::json& json;  ///< the frame line (docs/output.md)
  const std::string& line;     ///< its text, without the newline
};

/// A stats or end line, valid during the call only.
struct output_line {
  const nlohmann::json& json;
  const std::string& line;
};

/// What a sink learns when the run starts.
struct run_context {
  const settings& config;
  const pipeline& pipe;
  bool live = false;  ///< a live source (frames at the audio's pace, periodic stats lines)
};

class frame_sink {
 public:
  virtual ~frame_sink() = default;
  /// Before the first frame.
  virtual void start(const run_context&) {}
  /// Before the frame line is made: a sink may add to the frame's result what the line must carry (the track
  /// ports' slots, run/separate_sink.hpp).
  virtual void annotate(frame_result&, const pipeline&) {}
  virtual void frame(const frame_record& r) = 0;
  /// Adds the sink's own counters (drops, costs) to a stats line before it is written; `final` for the run's
  /// last one (the sink finishes its work first, so that its counts are final).
  virtual void add_stats(nlohmann::json&, bool /*final*/) {}
  /// Adds what the sink must say at the very end (e.g. what it lost) to the end line before it is written.
  virtual void add_end(nlohmann::json&) {}
  /// A stats or end line, after add_stats.
  virtual void line(const output_line&) {}
};

}  // namespace earshot
