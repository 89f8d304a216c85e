// SPDX-License-Identifier: MIT
// JSON Lines output (docs/contracts.md "Output"): one object per line, written with nlohmann::json, each line
// given to the kernel whole by one write() (no stdio buffer): after a crash or kill -9 the file holds whole lines
// only, every line written before it (docs/output.md "Crash safety"). Frame, stats and end objects are built
// here so every writer (file runs, JACK, the network stream) emits the same lines. Not real-time code.
#pragma once

#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "earshot/core/geometry.hpp"
#include "earshot/core/rounding.hpp"
#include "earshot/pipeline/pipeline.hpp"

namespace earshot {

class line_writer {
 public:
  /// "-" writes to standard output. Throws runtime_failure when the file cannot be created.
  explicit line_writer(const std::string& path);
  ~line_writer();
  line_writer(const line_writer&) = delete;
  line_writer& operator=(const line_writer&) = delete;
  /// Writes one line; throws runtime_failure when the destination fails (disk full, closed pipe).
  void write(const nlohmann::json& line);
  /// Writes one line already serialised (json_line_text), adding the newline, with one write().
  void write_line(const std::string& text);
  const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
  std::string buffer_;  // the line and its newline
  int fd_ = -1;
  bool owned_ = false;
};

/// The text of one output line (no newline): compact, invalid UTF-8 replaced.
std::string json_line_text(const nlohmann::json& line);

/// A point as {"x","y","z","azimuth","elevation","distance"}.
nlohmann::json point_json(const located_point& p);
/// The frame line; sector maps only when `maps` is given; with a `world` pose, every position object (peak,
/// refined, estimate, tracks) also carries "world": {"x","y","z"} = world->to_world(position), m.
nlohmann::json frame_json(const frame_result& r, const sector_mapper* maps, const pose* world = nullptr);
/// How many frame lines frame_json() has built in this process (a run builds each frame's line once).
std::uint64_t frame_json_count() noexcept;

}  // namespace earshot
