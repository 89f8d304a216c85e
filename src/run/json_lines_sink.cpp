// SPDX-License-Identifier: MIT
#include "earshot/run/json_lines_sink.hpp"

namespace earshot {

void json_lines_sink::start(const run_context& c) {
  live_ = c.live;
  if (!out_) out_ = std::make_unique<line_writer>(path_);
}

void json_lines_sink::frame(const frame_record& r) {
  out_->write_line(r.line);
  if (live_) out_->flush();
}

void json_lines_sink::line(const output_line& l) {
  out_->write_line(l.line);
  if (live_ || l.json.value("type", "") == "end") out_->flush();
}

}  // namespace earshot
