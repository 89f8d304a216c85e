// SPDX-License-Identifier: MIT
// `earshot eval` of `earshot fuse`'s output (docs/eval.md "Fused positions"): fused lines against the world truth
// of a several-array scene (docs/scene.md "Several arrays"). Per frame, the truth sources active at t are assigned
// one to one to the fused sources within a gate (smallest summed distance); scores: the position error in metres
// of the assigned sources (median, p90), the detection share (active source-frames with a fused source assigned),
// id switches (changes of the fused id assigned to a truth source), fused sources left unassigned.
// Throws input_error for a truth that is not in world coordinates or a malformed line. Not real-time code.
#pragma once

#include <cstddef>
#include <istream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace earshot::eval {

struct fused_options {
  double gate_m = 1.0;  ///< a fused source farther than this from a truth source is not assigned to it
  std::string truth_name = "truth", estimates_name = "estimates";
};

struct fused_source_score {
  int id = 0;                       ///< truth source id
  std::size_t active_frames = 0;    ///< fused frames where it is active
  std::size_t detected_frames = 0;  ///< of those, with a fused source assigned
  double detection_share = 0;
  double median_m = 0, p90_m = 0;  ///< position error of the assigned fused source
  std::size_t id_switches = 0;
  std::vector<long long> fused_ids;  ///< assigned to it, in order of first assignment
};

struct fused_report {
  std::size_t frames = 0;  ///< fused lines
  std::size_t active_source_frames = 0, detected_source_frames = 0;
  double detection_share = 0;
  double median_m = 0, p90_m = 0;  ///< over every assigned source-frame
  double median_sigma_m = 0;       ///< the assigned sources' own sigma_m
  std::size_t unassigned = 0;      ///< fused source-frames not assigned to any truth source
  std::size_t id_switches = 0;     ///< summed over the sources
  std::vector<fused_source_score> sources;
  double gate_m = 1.0;
  nlohmann::json to_json() const;
  std::string to_table() const;
};

/// Whether a JSON Lines text holds a line of type "fused" (how `earshot eval` tells fuse's output from run's).
bool has_fused_lines(std::istream& in);

fused_report evaluate_fused(const nlohmann::json& truth, std::istream& fused_jsonl, const fused_options& opt);

}  // namespace earshot::eval
