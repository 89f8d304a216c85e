// SPDX-License-Identifier: MIT
// The beamformer's maximum (paper section 3.3): find_peak, the grid point of maximum energy, and peak_refiner,
// the maximum between grid points, searched on the beamformer's energy in direction and distance.
// refine() is noexcept and allocation-free.
#pragma once

#include <cstddef>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

struct peak_result {
  std::size_t index = 0;
  float energy = 0.0f;
};
peak_result find_peak(const energy_map& map) noexcept;

/// The peak refined between grid points: a local search of the beamformer energy in direction (down to a
/// quarter of a degree) and in distance (log-spaced between the smallest and largest sphere), alternated twice.
/// `grid_index` is the grid point nearest to the refined maximum: on the sphere nearest the refined distance, in
/// the grid direction nearest the refined direction. Deciding the sphere after refining keeps the grid's
/// direction quantisation (about 2 degrees, worth a sample of delay on a 0.2 m array) from choosing the sphere.
struct refined_peak {
  vec3 position;
  float energy = 0.0f;
  std::size_t grid_index = 0;
};

class srp_beamformer;

class peak_refiner {
 public:
  peak_refiner(const settings& s, const sphere_grid& grid);
  refined_peak refine(const srp_beamformer& beam, std::size_t peak_index) const noexcept;

 private:
  const sphere_grid& grid_;
  std::vector<double> radii_;  // candidate distances
  double step_deg_;            // first direction step
};

}  // namespace earshot
