// SPDX-License-Identifier: MIT
#include "earshot/core/fold.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace earshot {
namespace {

constexpr double flat_m = 1e-3;  // microphones within 1 mm of a plane (a line) make a planar (linear) array

struct named_direction {
  const char* name;
  vec3 v;
};
constexpr named_direction directions[] = {{"upper", {0, 0, 1}}, {"lower", {0, 0, -1}}, {"front", {1, 0, 0}},
                                          {"back", {-1, 0, 0}}, {"left", {0, 1, 0}},   {"right", {0, -1, 0}}};

vec3 direction_named(const std::string& name) {
  for (const auto& d : directions)
    if (name == d.name) return d.v;
  throw std::invalid_argument("unknown hemisphere '" + name + "'");
}

}  // namespace

const char* shape_name(array_shape s) noexcept {
  return s == array_shape::planar ? "planar" : s == array_shape::linear ? "linear" : "spatial";
}

array_shape ambiguity_fold::shape_of(const std::vector<vec3>& mics, vec3& centre, vec3& axis) noexcept {
  centre = {};
  axis = {};
  if (mics.empty()) return array_shape::spatial;
  for (const auto& m : mics) centre = centre + m;
  centre = (1.0 / static_cast<double>(mics.size())) * centre;
  // The line through the two microphones farthest apart, then the microphone farthest from that line.
  std::size_t a = 0, b = 0;
  double widest = 0.0;
  for (std::size_t i = 0; i < mics.size(); ++i)
    for (std::size_t j = i + 1; j < mics.size(); ++j)
      if (const double d = norm(mics[i] - mics[j]); d > widest) {
        widest = d;
        a = i;
        b = j;
      }
  if (widest <= flat_m) return array_shape::spatial;  // not an array; the config reader rejects it
  const vec3 line = normalized(mics[b] - mics[a]);
  auto off_line = [&](vec3 p) {
    const vec3 q = p - mics[a];
    return q - dot(q, line) * line;
  };
  vec3 far{};
  for (const auto& m : mics)
    if (norm(off_line(m)) > norm(far)) far = off_line(m);
  if (norm(far) <= flat_m) {
    axis = line;
    return array_shape::linear;
  }
  const vec3 normal = normalized(cross(line, far));
  for (const auto& m : mics)
    if (std::abs(dot(m - mics[a], normal)) > flat_m) return array_shape::spatial;
  axis = normal;
  return array_shape::planar;
}

ambiguity_fold::ambiguity_fold(const std::vector<vec3>& mics, const std::string& hemisphere) {
  shape_ = shape_of(mics, centre_, axis_);
  if (shape_ == array_shape::spatial || hemisphere == "none") return;
  std::string name = hemisphere;
  if (name == "auto") {
    // A flat array takes the side its normal points most towards among up, forward and left (a board lying on
    // a table hears what is above it); a line takes the half-plane of the first of forward, left and up that is
    // most nearly perpendicular to it (sources at the line's height, in front of it).
    if (shape_ == array_shape::planar) {
      const double z = std::abs(axis_.z), x = std::abs(axis_.x), y = std::abs(axis_.y);
      name = z >= x && z >= y ? "upper" : x >= y ? "front" : "left";
    } else {
      const double f = std::abs(axis_.x), l = std::abs(axis_.y), u = std::abs(axis_.z);
      name = f <= l && f <= u ? "front" : l <= u ? "left" : "upper";
    }
  }
  const vec3 h = direction_named(name);
  if (shape_ == array_shape::planar) {
    const double s = dot(axis_, h);
    if (std::abs(s) < 0.5)
      throw std::invalid_argument("hemisphere '" + name +
                                  "' cannot resolve this planar array's mirror ambiguity (its plane is within 30 "
                                  "degrees of that direction); expected none, auto or a direction within 60 degrees "
                                  "of the plane's normal");
    if (s < 0.0) axis_ = -1.0 * axis_;
  } else {
    const vec3 perp = h - dot(h, axis_) * axis_;
    if (norm(perp) < 0.5)
      throw std::invalid_argument("hemisphere '" + name +
                                  "' cannot resolve this linear array's ambiguity (the line is within 30 degrees "
                                  "of that direction); expected none, auto or a direction across the line");
    prefer_ = normalized(perp);
  }
  active_ = true;
  assumed_ = std::move(name);
}

vec3 ambiguity_fold::apply(vec3 p) const noexcept {
  if (!active_) return p;
  const vec3 q = p - centre_;
  if (shape_ == array_shape::planar) {
    const double s = dot(q, axis_);
    return s >= 0.0 ? p : p - (2.0 * s) * axis_;
  }
  const double along = dot(q, axis_);
  const vec3 across = q - along * axis_;
  return centre_ + along * axis_ + norm(across) * prefer_;
}

}  // namespace earshot
