// SPDX-License-Identifier: MIT
// The JSON Lines output of a run (io/json_lines.hpp; docs/output.md): every frame, stats and end line, whole.
// Each line goes to the kernel whole, as it is made (io/json_lines.hpp): a follower of the file sees each frame
// at once, and a kill -9 loses at most the hop being processed, never half a line. The file is opened only when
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
};

}  // namespace earshot
