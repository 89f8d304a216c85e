// SPDX-License-Identifier: MIT
// What a run shows on the terminal (stderr), as sinks of the run (run/sink.hpp): the progress of a file run, and
// the demo's live view (the peak, the estimate and the centre-height sector map unrolled).
#pragma once

#include <cstdint>

#include "earshot/run/sink.hpp"

namespace earshot::cli {

/// "\rN/TOTAL frames" every 20 frames, "N frames done" at the end.
class progress_sink final : public frame_sink {
 public:
  explicit progress_sink(std::int64_t total_frames) : total_(total_frames) {}
  void frame(const frame_record& r) override;
  void line(const output_line& l) override;

 private:
  std::int64_t total_, frames_ = 0;
};

/// Redraws the view in place every `every` frames.
class terminal_view_sink final : public frame_sink {
 public:
  explicit terminal_view_sink(int every = 4) : every_(every) {}
  void frame(const frame_record& r) override;

 private:
  int every_;
  std::int64_t frames_ = 0;
  bool first_ = true;
};

}  // namespace earshot::cli
