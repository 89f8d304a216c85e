// SPDX-License-Identifier: MIT
// The JSON Lines output of a run (io/json_lines.hpp; docs/output.md): every frame, stats and end line, whole.
// Offline runs write through the stream's buffer (flushed per line on a pipe, socket or terminal); live runs
// flush every line, so that a follower of the file sees each frame as it is made. The file is opened only when
// the run starts, so that an input or device rejected before then leaves an existing file as it was.
#pragma once

#include <memory>
#include <string>

#include "earshot/io/json_lines.hpp"
#include "earshot/run/sink.hpp"

namespace earshot {

class json_lines_sink final : public frame_sink {
 public:
  /// "-" is standard output.
  explicit json_lines_sink(std::string path) : path_(std::move(path)) {}
  void start(const run_context& c) override;
  void frame(const frame_record& r) override;
  void line(const output_line& l) override;

 private:
  std::string path_;
  std::unique_ptr<line_writer> out_;
  bool live_ = false;
};

}  // namespace earshot
