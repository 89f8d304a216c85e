// SPDX-License-Identifier: MIT
#include "earshot/reduce/sector_maps.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace earshot {

sector_mapper::sector_mapper(const settings& s, const sphere_grid& grid)
    : num_layers_(static_cast<int>(s.sector_heights_m.size())),
      num_sectors_(s.sectors),
      num_fields_(static_cast<int>(grid.num_spheres())),
      alpha_(s.sector_alpha),
      heights_(s.sector_heights_m) {
  // Distance fields: borders halfway between consecutive sphere radii (paper Fig. 4).
  std::vector<double> radii = grid.radii();
  std::sort(radii.begin(), radii.end());
  for (std::size_t i = 0; i + 1 < radii.size(); ++i) borders_.push_back(0.5 * (radii[i] + radii[i + 1]));
  const std::size_t cells = static_cast<std::size_t>(num_layers_) * num_sectors_ * num_fields_;
  count_.assign(cells, 0.0f);
  accum_.assign(cells, 0.0f);
  values_.assign(cells, 0.0f);
  cell_.resize(grid.num_points());
  for (std::size_t p = 0; p < grid.num_points(); ++p) {
    int layer, sector, field;
    cell_of(grid.points()[p], layer, sector, field);
    cell_[p] = static_cast<std::uint32_t>(cell_index(layer, sector, field));
    count_[cell_[p]] += 1.0f;
  }
}

void sector_mapper::cell_of(vec3 p, int& layer, int& sector, int& field) const noexcept {
  // Sector 0 is centred on azimuth 0 (straight ahead); indices grow counter-clockwise (towards +y, the left).
  const double width = 360.0 / num_sectors_;
  double az = azimuth_deg(p) + width / 2.0;
  az = std::fmod(az + 720.0, 360.0);
  sector = std::min(num_sectors_ - 1, static_cast<int>(az / width));
  const double horizontal = std::hypot(p.x, p.y);
  field = static_cast<int>(std::upper_bound(borders_.begin(), borders_.end(), horizontal) - borders_.begin());
  layer = 0;
  for (int i = 1; i < num_layers_; ++i)
    if (std::abs(p.z - heights_[static_cast<std::size_t>(i)]) <
        std::abs(p.z - heights_[static_cast<std::size_t>(layer)]))
      layer = i;
}

void sector_mapper::process(const energy_map& map, float activity_probability) noexcept {
  float max_e = 0.0f;
  for (float e : map.values) max_e = std::max(max_e, e);
  std::fill(accum_.begin(), accum_.end(), 0.0f);
  if (max_e > 0.0f) {
    const float inv = 1.0f / max_e;
    for (std::size_t p = 0; p < map.values.size(); ++p) accum_[cell_[p]] += std::max(map.values[p], 0.0f) * inv;
  }
  float max_avg = 0.0f;
  for (std::size_t c = 0; c < accum_.size(); ++c) {
    accum_[c] = count_[c] > 0 ? accum_[c] / count_[c] : 0.0f;
    max_avg = std::max(max_avg, accum_[c]);
  }
  const float gain = max_avg > 0.0f ? std::clamp(activity_probability, 0.0f, 1.0f) / max_avg : 0.0f;
  const auto a = static_cast<float>(alpha_);
  for (std::size_t c = 0; c < values_.size(); ++c)
    values_[c] = std::clamp(values_[c] * (1.0f - a) + accum_[c] * gain * a, 0.0f, 1.0f);
}

}  // namespace earshot
