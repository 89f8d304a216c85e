// SPDX-License-Identifier: MIT
// The paper's estimate (section 3.4): the mean energy per grid point over the last n frames, then the
// energy-weighted mean position of the l points with the highest mean energy; none until n frames were seen.
// process() is noexcept and allocation-free.
#pragma once

#include <cstdint>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/beam/lag_search.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

/// Two ways to the same figures: from whole maps (process(map): any beamformer), or, with the frequency-domain
/// beamformer, from its correlations (process(rows, ...)). A map is linear in the pairs' upsampled correlations,
/// so the sum of the last n maps is the map of the sum of their correlations (each scaled by its frame's 1 / S);
/// the l best points of that sum are found coarse to fine (beam/lag_search.hpp) without any whole map. Equal to
/// the map path up to float round-off (the sums are taken in a different order).
class two_step_average {
 public:
  two_step_average(const settings& s, const sphere_grid& grid);
  /// The correlation path: `row_values` = pairs x upsampled lags per frame (srp_frequency::layout()).
  two_step_average(const settings& s, const sphere_grid& grid, std::size_t row_values);
  /// Adds a frame's map; sets has_estimate and estimate.
  void process(const energy_map& map, bool& has_estimate, vec3& estimate) noexcept;
  /// Adds a frame's correlations `rows` (row_values of them) times `scale`, searched with `search`.
  void process(const float* rows, float scale, lag_search& search, bool& has_estimate, vec3& estimate) noexcept;

 private:
  const sphere_grid& grid_;
  int n_, l_;
  std::size_t width_;            // values per frame: grid points, or row_values
  std::vector<float> history_;   // n x width_
  std::vector<double> sum_;      // width_
  std::vector<float> sum_rows_;  // the correlation path: sum_ in float, to search
  std::vector<lag_search::hit> hits_;
  std::vector<std::uint32_t> order_;  // the best points, best first
  std::vector<double> best_;          // their summed energies
  int next_ = 0, seen_ = 0;
  bool add(const float* values, float scale) noexcept;  // into history_ and sum_; whether n frames were seen
  vec3 weighted_mean(std::size_t kept) const noexcept;  // from order_ and best_ (kept of them, l + 1 at most)
};

}  // namespace earshot
