// SPDX-License-Identifier: MIT
// The paper's sector maps (section 3.4, eq. 6): sectors x distance fields x height layers, each value in [0, 1],
// v_t = v_(t-1) (1 - alpha) + avg alpha, from the energies of the grid points nearest each cell.
// process() is noexcept and allocation-free.
#pragma once

#include <cstdint>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

class sector_mapper {
 public:
  sector_mapper(const settings& s, const sphere_grid& grid);
  /// Updates the maps with this frame's energies, weighted by the frame's activity probability.
  void process(const energy_map& map, float activity_probability) noexcept;
  int num_layers() const noexcept { return num_layers_; }
  int num_sectors() const noexcept { return num_sectors_; }
  int num_fields() const noexcept { return num_fields_; }
  const std::vector<double>& heights() const noexcept { return heights_; }
  /// values()[(layer * sectors + sector) * fields + field]
  const std::vector<float>& values() const noexcept { return values_; }
  /// Cell of a position (for tests and the viewer): layer, sector, field.
  void cell_of(vec3 p, int& layer, int& sector, int& field) const noexcept;
  std::size_t cell_index(int layer, int sector, int field) const noexcept {
    return (static_cast<std::size_t>(layer) * num_sectors_ + sector) * num_fields_ + field;
  }

 private:
  int num_layers_, num_sectors_, num_fields_;
  double alpha_;
  std::vector<double> heights_, borders_;
  std::vector<std::uint32_t> cell_;  // per grid point
  std::vector<float> count_;         // points per cell
  std::vector<float> accum_, values_;
};

}  // namespace earshot
