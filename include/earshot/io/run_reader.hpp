// SPDX-License-Identifier: MIT
// Reads back what earshot writes, for `earshot eval` and `earshot plot`: a run's JSON Lines (docs/output.md: frame,
// stats, end and error lines) and a simulator truth (docs/scene.md "Truth"), into plain structs, checking the type
// of every field. Problems go to a problem_list (one per file): each names FILE:LINE:COL (the JSON Lines line; for
// the truth file the place of a JSON syntax error), the key, the value as written and what was expected; at most
// problem_list::max_kept are kept, the rest counted. Lines nested deeper than max_nesting are rejected before they
// reach the JSON parser. Positions in the array frame (core/geometry.hpp): metres, degrees, seconds.
// Not real-time code.
#pragma once

#include <cstddef>
#include <cstdint>
#include <istream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "earshot/core/diagnostics.hpp"
#include "earshot/core/geometry.hpp"

namespace earshot::io {

/// The problems of one input file: the project's one collector (core/diagnostics.hpp), keeping the first 20.
class problem_list : public diagnostics {
 public:
  static constexpr std::size_t max_kept = 20;

  explicit problem_list(std::string file) : diagnostics(std::move(file), max_kept) {}
  using diagnostics::add;
  /// `value` (may be null) is shown as JSON.
  void add(int line, std::string key_path, const nlohmann::json* value, std::string message);
};

/// Deepest nesting of arrays and objects accepted in a line or a truth file.
constexpr int max_nesting = 64;

/// Parses one JSON text. On a syntax error, a number out of range or nesting deeper than max_nesting, adds a
/// problem (at `line`, or at the line:column of the error inside `text` when `line` is 0) and returns nothing.
/// `expected` ends the message ("expected one JSON object per line").
std::optional<nlohmann::json> parse_json(std::string_view text, int line, const std::string& expected,
                                         problem_list& problems);

/// A position as written: x, y, z (m), or azimuth, elevation (degrees) and distance (m, 1 when absent).
/// The values not written are computed from the others.
struct point {
  vec3 p{};
  double azimuth_deg = 0, elevation_deg = 0, distance_m = 0;
  std::optional<double> energy;          ///< `peak` and `refined` only, when written
  std::optional<double> distance_sigma;  ///< m, >= 0; `refined`, `estimate` and tracks, when written
};

struct track_point {
  long long id = 0;
  point at;
};

/// One height layer of a frame's sector maps.
struct sector_layer {
  double height_m = 0;
  std::vector<std::vector<double>> values;  ///< [sector][distance field], in [0, 1]
};

struct frame_line {
  int line = 0;                       ///< in the file, 1-based
  std::optional<std::int64_t> frame;  ///< hop index, when written
  double t_s = 0;                     ///< centre of the analysis frame
  bool active = false;
  std::optional<point> peak, refined, estimate;  ///< empty when null or absent
  std::vector<track_point> tracks;               ///< empty when null or absent (older runs)
  std::vector<sector_layer> sector_maps;         ///< empty when absent; the same shape on every line
};

/// The fields of the end lines (each from the last end line that has it).
struct end_fields {
  std::optional<double> hop_s, frame_s, average_n;
};

struct stats_line {
  int line = 0;
  nlohmann::json fields;  ///< the whole object (docs/output.md "stats")
};

struct error_line {
  int line = 0;
  std::string message;  ///< its "message", when a string
};

struct run_output {
  std::vector<frame_line> frames;
  std::vector<stats_line> stats;
  std::vector<error_line> errors;
  end_fields end;
};

/// Reads JSON Lines; blank lines are skipped (and counted), lines of other types ignored. Every problem is added
/// to `problems` (their file name is the one used); frames with a problem are left out.
run_output read_run(std::istream& in, problem_list& problems);

/// read_run() on a file; a file that cannot be opened is one problem.
run_output read_run_file(const std::string& path, problem_list& problems);

struct truth_source {
  long long id = 0;                                 ///< its "id", else its 1-based place in "sources"
  std::vector<double> t_s;                          ///< sample times, non-decreasing
  std::vector<vec3> positions_m;                    ///< one per sample time
  std::vector<double> changes_s;                    ///< as written
  std::vector<std::pair<double, double>> active_s;  ///< [start, end] intervals, start <= end
};

struct truth {
  std::optional<double> duration_s;
  std::vector<truth_source> sources;
  std::vector<vec3> mics_m;  ///< empty when absent
};

/// Checks a parsed truth (problems have no line).
truth read_truth(const nlohmann::json& j, problem_list& problems);

/// Reads and checks a truth file; a file that cannot be opened is one problem.
truth read_truth_file(const std::string& path, problem_list& problems);

}  // namespace earshot::io
