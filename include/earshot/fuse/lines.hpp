// SPDX-License-Identifier: MIT
// What `earshot fuse` reads and writes (docs/fuse.md, docs/contracts.md): an array's frame line (docs/output.md)
// turned into bearing observations in the world with the array's pose, the pose read from the array's effective
// config text (published retained at earshot/<array>/config), and the fused line
//   {"type":"fused","t":..,"sources":[{"id","x","y","z","sigma_m","arrays","speech"}],"stamps":{array: t}}.
// Not real-time code.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "earshot/core/geometry.hpp"
#include "earshot/fuse/aligner.hpp"
#include "earshot/fuse/fuser.hpp"

namespace earshot::fuse {

/// An array's place in the world, from its config.
struct array_pose {
  std::string name;  ///< array.name
  bool has_pose = false;
  pose world;  ///< the identity without array.pose{}
};

/// Reads array.name and array.pose from a config text; throws input_error (naming `where`) when it is not a
/// valid config.
array_pose pose_from_config_text(const std::string& text, const std::string& where);

/// The tracks of a frame line as observations: direction = R p / |p| for the array-frame position p, origin = the
/// pose's translation, range = |p|, activity and speech when present. Returns nothing (and sets `why`) when the
/// line is not a frame object with a number t and a tracks array of positions.
std::optional<array_observations> observations_from_frame(const nlohmann::json& frame, const array_pose& pose,
                                                          std::string& why);

/// The fused line of one step (positions rounded to 0.1 mm, sigma to 0.1 mm, speech to 0.001; speech null when
/// no array gave it).
nlohmann::json fused_json(const aligned_step& step, const std::vector<fused_source>& sources);

}  // namespace earshot::fuse
