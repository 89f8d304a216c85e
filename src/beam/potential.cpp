// SPDX-License-Identifier: MIT
#include "earshot/beam/potential.hpp"

#include <algorithm>
#include <cmath>

#include "earshot/beam/srp.hpp"

namespace earshot {

float source_probability(float snr, float threshold) noexcept {
  if (!(threshold > 0.0f) || !std::isfinite(snr)) return 0.0f;
  const float z = (snr - threshold) / (0.15f * threshold);
  return 1.0f / (1.0f + std::exp(-std::clamp(z, -60.0f, 60.0f)));
}

potential_finder::potential_finder(const settings& s, const sphere_grid& grid)
    : grid_(grid),
      refiner_(s, grid),
      count_(std::clamp(s.tracker.potential_sources, 1, max_potential_sources)),
      suppress_samples_(static_cast<float>(s.tracker.suppress_samples)),
      threshold_(s.activity_threshold_sigma),
      floor_ratio_(s.activity_floor_ratio),
      scratch_(grid.num_points()),
      masked_(grid.points_per_sphere(), 0) {}

void potential_finder::process(srp_beamformer& beam, const energy_map& map, const refined_peak& first,
                               const activity_result& activity, potential_set& out) noexcept {
  const float sigma = map.noise_sigma;
  const auto threshold = static_cast<float>(std::max(threshold_, floor_ratio_ * activity.floor));
  auto add = [&](vec3 position, float energy, double inverse_distance_sigma) {
    potential_source& p = out.items[static_cast<std::size_t>(out.count)];
    p.position = position;
    p.energy = energy;
    p.inverse_distance_sigma = inverse_distance_sigma;
    p.snr = sigma > 0.0f && std::isfinite(energy) ? energy / sigma : 0.0f;
    p.probability = source_probability(p.snr, threshold);
    p.novelty = out.count == 0 ? 1.0f : source_probability(p.snr, secondary_factor * threshold);
    p.may_start = true;
    ++out.count;
  };
  out.count = 0;
  add(first.position, first.energy, first.inverse_distance_sigma);
  if (count_ == 1 || out.items[0].probability < stop_probability) return;

  // Frequency domain: zero the found source's lags and recompute. Otherwise: mask directions on a copy.
  bool suppressing = beam.suppress(first.position, suppress_samples_);
  if (!suppressing) {
    std::copy(map.values.begin(), map.values.end(), scratch_.values.begin());
    std::fill(masked_.begin(), masked_.end(), 0);
  }
  const double mask_cos = std::cos(deg_to_rad(mask_deg));
  const std::size_t per_sphere = grid_.points_per_sphere();
  vec3 found = first.position;
  const bool searching = beam.searches();
  for (int q = 1; q < count_; ++q) {
    peak_result pk;
    if (suppressing && searching) {
      beam.best(1, &pk);  // coarse to fine on the suppressed correlations: no map
    } else if (suppressing) {
      beam.recompute(scratch_);
      pk = find_peak(scratch_);
    } else {
      const vec3 u = normalized(found);
      for (std::size_t k = 0; k < per_sphere; ++k)
        if (dot(grid_.directions()[k], u) >= mask_cos) masked_[k] = 1;
      for (std::size_t p = 0; p < scratch_.values.size(); ++p)
        if (masked_[grid_.direction_of(p)] != 0) scratch_.values[p] = -1e30f;
      pk = find_peak(scratch_);
    }
    refined_peak rp = refiner_.refine(beam, pk.index, sigma);
    if (!suppressing) {
      // The refinement climbs the unmasked map: a grid maximum just outside a mask can climb back towards an
      // earlier source. Then the grid point itself is the maximum found.
      const vec3 d = normalized(rp.position);
      for (int i = 0; i < out.count; ++i)
        if (dot(d, normalized(out.items[static_cast<std::size_t>(i)].position)) >= mask_cos) {
          rp.position = grid_.points()[pk.index];
          rp.energy = pk.energy;
          break;
        }
    }
    add(rp.position, rp.energy, rp.inverse_distance_sigma);
    if (out.items[static_cast<std::size_t>(q)].probability < stop_probability) break;
    found = rp.position;
    if (suppressing && q + 1 < count_) suppressing = beam.suppress(found, suppress_samples_);
  }
}

}  // namespace earshot
