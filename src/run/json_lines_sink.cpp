// SPDX-License-Identifier: MIT
#include "earshot/run/json_lines_sink.hpp"

namespace earshot {

void json_lines_sink::start(const run_context&) {
  if (!out_) out_ = std::make_unique<line_writer>(path_);
}

void json_lines_sink::frame(const frame_record& r) { out_->write_line(r.line); }

void json_lines_sink::line(const output_line& l) { out_->write_line(l.line); }

}  // namespace earshot
