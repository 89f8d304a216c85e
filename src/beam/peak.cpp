// SPDX-License-Identifier: MIT
#include "earshot/beam/peak.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "earshot/beam/srp.hpp"

namespace earshot {

peak_result find_peak(const energy_map& map) noexcept {
  peak_result r;
  r.energy = -std::numeric_limits<float>::infinity();
  for (std::size_t i = 0; i < map.values.size(); ++i)
    if (map.values[i] > r.energy) {
      r.energy = map.values[i];
      r.index = i;
    }
  if (map.values.empty()) r.energy = 0.0f;
  return r;
}

peak_refiner::peak_refiner(const settings&, const sphere_grid& grid) : grid_(grid) {
  const auto [lo, hi] = std::minmax_element(grid.radii().begin(), grid.radii().end());
  constexpr int count = 40;
  for (int i = 0; i < count; ++i) radii_.push_back(*lo * std::pow(*hi / *lo, static_cast<double>(i) / (count - 1)));
  for (double r : grid.radii()) radii_.push_back(r);
  std::sort(radii_.begin(), radii_.end());
  // Neighbouring directions of a depth-d icosphere are about 63.4 / 2^d degrees apart.
  const double spacing = 63.4 / std::pow(2.0, std::log2(std::sqrt((grid.points_per_sphere() - 2) / 10.0)));
  step_deg_ = spacing / 4.0;
}

refined_peak peak_refiner::refine(const srp_beamformer& beam, std::size_t peak_index) const noexcept {
  vec3 dir = grid_.directions()[grid_.direction_of(peak_index)];
  double r = grid_.radii()[grid_.sphere_of(peak_index)];
  float best = beam.energy_at(r * dir);
  for (int round = 0; round < 2; ++round) {
    // Direction: two 5 x 5 patches in the tangent plane, the second four times finer.
    for (double step : {step_deg_, step_deg_ / 4.0}) {
      const vec3 helper = std::abs(dir.z) < 0.9 ? vec3{0, 0, 1} : vec3{1, 0, 0};
      const vec3 u = normalized(cross(dir, helper)), v = cross(dir, u);
      const double h = deg_to_rad(step);
      vec3 best_dir = dir;
      for (int a = -2; a <= 2; ++a)
        for (int b = -2; b <= 2; ++b) {
          if (a == 0 && b == 0) continue;
          const vec3 d = normalized(dir + (a * h) * u + (b * h) * v);
          const float e = beam.energy_at(r * d);
          if (e > best) best = e, best_dir = d;
        }
      dir = best_dir;
    }
    // Distance along the refined direction.
    for (double cand : radii_) {
      const float e = beam.energy_at(cand * dir);
      if (e > best) best = e, r = cand;
    }
  }
  refined_peak out;
  out.position = r * dir;
  out.energy = best;
  std::size_t sphere = 0;
  for (std::size_t i = 1; i < grid_.num_spheres(); ++i)
    if (std::abs(grid_.radii()[i] - r) < std::abs(grid_.radii()[sphere] - r)) sphere = i;
  std::size_t direction = 0;
  double best_dot = -2;
  for (std::size_t k = 0; k < grid_.points_per_sphere(); ++k) {
    const double c = dot(grid_.directions()[k], dir);
    if (c > best_dot) best_dot = c, direction = k;
  }
  out.grid_index = sphere * grid_.points_per_sphere() + direction;
  return out;
}

}  // namespace earshot
