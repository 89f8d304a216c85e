// SPDX-License-Identifier: MIT
// The mirror ambiguity of flat and straight arrays (docs/arrays.md "Hemisphere"). Delays between microphones
// that all lie in one plane are the same for a point and for its mirror image across that plane; for
// microphones on one line, for every point of the circle around the line through it. The beamformer's energy is
// then equal at those points, and which of them a search reports is chance. `array.hemisphere` says which one
// the user wants: `ambiguity_fold` maps every position the chain reports into that half (a plane's side, or for
// a line the half-plane that holds the line and the preferred direction). Nothing changes for an array whose
// microphones span three dimensions.
#pragma once

#include <string>
#include <vector>

#include "earshot/core/geometry.hpp"

namespace earshot {

enum class array_shape { spatial, planar, linear };
/// "spatial", "planar" or "linear": the word the stats lines and --print-config write.
const char* shape_name(array_shape s) noexcept;

class ambiguity_fold {
 public:
  /// `mics`: positions in the array frame; `hemisphere`: auto, none, upper, lower, front, back, left, right
  /// (already checked by the config reader). Throws std::invalid_argument when the named half cannot resolve
  /// this array's ambiguity (e.g. `upper` for a vertical planar array): the config reader reports it.
  ambiguity_fold(const std::vector<vec3>& mics, const std::string& hemisphere);

  array_shape shape() const noexcept { return shape_; }
  bool folds() const noexcept { return active_; }
  /// The half in use: "none" (spatial array, or hemisphere none), else upper / lower / front / ... .
  const std::string& assumed() const noexcept { return assumed_; }
  /// p, or its equivalent in the assumed half (same delays at every microphone).
  vec3 apply(vec3 p) const noexcept;

  /// Shape by the spread of the microphones about their centroid: the smallest principal extent below
  /// `flat_m` (1 mm) makes a plane, the two smallest a line.
  static array_shape shape_of(const std::vector<vec3>& mics, vec3& centre, vec3& axis) noexcept;

 private:
  array_shape shape_ = array_shape::spatial;
  bool active_ = false;
  std::string assumed_ = "none";
  vec3 centre_, axis_;  // plane: its normal, pointing into the assumed half; line: its direction
  vec3 prefer_;         // line: the unit vector, perpendicular to the line, of the assumed half-plane
};

}  // namespace earshot
