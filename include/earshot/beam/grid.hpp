// SPDX-License-Identifier: MIT
// The search grid (paper section 2): concentric spheres at the configured radii, each carrying the vertices of a
// recursively subdivided icosahedron (10 * 4^depth + 2 points: 2562 at depth 4), centred on the array origin.
// Points are stored sphere by sphere; every sphere has the same directions in the same order, so point
// s * points_per_sphere + k lies on sphere s in direction k. Built once at start-up; not real-time code.
#pragma once

#include <cstddef>
#include <vector>

#include "earshot/core/geometry.hpp"

namespace earshot {

/// Unit vectors of a subdivided icosahedron (depth 0 = the 12 icosahedron vertices).
std::vector<vec3> icosphere_directions(int depth);

class sphere_grid {
 public:
  sphere_grid(const std::vector<double>& radii_m, int depth);

  std::size_t num_points() const noexcept { return points_.size(); }
  std::size_t num_spheres() const noexcept { return radii_.size(); }
  std::size_t points_per_sphere() const noexcept { return directions_.size(); }
  const std::vector<vec3>& points() const noexcept { return points_; }
  const std::vector<vec3>& directions() const noexcept { return directions_; }
  const std::vector<double>& radii() const noexcept { return radii_; }
  std::size_t sphere_of(std::size_t point) const noexcept { return point / directions_.size(); }
  std::size_t direction_of(std::size_t point) const noexcept { return point % directions_.size(); }

 private:
  std::vector<double> radii_;
  std::vector<vec3> directions_;
  std::vector<vec3> points_;
};

}  // namespace earshot
