// SPDX-License-Identifier: MIT
#include "earshot/post/post.hpp"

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
  for (int i = 0; i < count; ++i)
    radii_.push_back(*lo * std::pow(*hi / *lo, static_cast<double>(i) / (count - 1)));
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

activity_detector::activity_detector(const settings& s)
    : threshold_(s.activity_threshold_sigma), ratio_(s.activity_floor_ratio), num_sub_(8),
      sub_min_(8, 0.0f), current_min_(std::numeric_limits<float>::infinity()) {
  const double hop_s = s.hop_samples / s.sample_rate_hz;
  sub_len_ = std::max(1, static_cast<int>(std::lround(s.activity_floor_window_s / hop_s / num_sub_)));
}

void activity_detector::process(float peak_energy, float noise_sigma, activity_result& out) noexcept {
  const float snr = noise_sigma > 0.0f && std::isfinite(peak_energy) ? peak_energy / noise_sigma : 0.0f;
  // Minimum statistics: the floor is the minimum over num_sub_ sub-windows; until all have been seen, the time
  // before the input started counts as unknown (floor 0), so a sound present from the start is a source.
  current_min_ = std::min(current_min_, snr);
  if (++sub_count_ >= sub_len_) {
    sub_min_[static_cast<std::size_t>(sub_pos_)] = current_min_;
    sub_pos_ = (sub_pos_ + 1) % num_sub_;
    filled_ = std::min(filled_ + 1, num_sub_);
    sub_count_ = 0;
    current_min_ = std::numeric_limits<float>::infinity();
  }
  float floor = 0.0f;
  if (filled_ == num_sub_) {
    floor = std::min(*std::min_element(sub_min_.begin(), sub_min_.end()), current_min_);
  }
  const double needed = std::max(threshold_, ratio_ * floor);
  out.snr = snr;
  out.floor = floor;
  out.active = snr > needed;
  out.probability = static_cast<float>(1.0 / (1.0 + std::exp(-(snr - needed) / (0.15 * needed))));
}

two_step_average::two_step_average(const settings& s, const sphere_grid& grid)
    : grid_(grid), n_(s.average_frames), l_(std::min<int>(s.average_points, static_cast<int>(grid.num_points()))),
      history_(static_cast<std::size_t>(n_) * grid.num_points(), 0.0f), sum_(grid.num_points(), 0.0),
      order_(grid.num_points()) {}

void two_step_average::process(const energy_map& map, bool& has_estimate, vec3& estimate) noexcept {
  const std::size_t points = grid_.num_points();
  float* slot = history_.data() + static_cast<std::size_t>(next_) * points;
  for (std::size_t p = 0; p < points; ++p) {
    sum_[p] += static_cast<double>(map.values[p]) - slot[p];
    slot[p] = map.values[p];
  }
  next_ = (next_ + 1) % n_;
  if (next_ == 0) {
    // Once per window, recompute the running sum exactly so float/double round-off cannot drift.
    std::fill(sum_.begin(), sum_.end(), 0.0);
    for (int f = 0; f < n_; ++f)
      for (std::size_t p = 0; p < points; ++p) sum_[p] += history_[static_cast<std::size_t>(f) * points + p];
  }
  seen_ = std::min(seen_ + 1, n_);
  has_estimate = seen_ >= n_;
  if (!has_estimate) return;
  // The l best points and the first one left out: one pass keeping a small sorted list (l is small), far
  // cheaper than sorting all points.
  const std::size_t cap = std::min(points, static_cast<std::size_t>(l_) + 1);
  std::size_t kept = 0;
  for (std::size_t p = 0; p < points; ++p) {
    const double v = sum_[p];
    if (kept == cap && v <= sum_[order_[kept - 1]]) continue;
    std::size_t i = kept < cap ? kept++ : kept - 1;
    while (i > 0 && sum_[order_[i - 1]] < v) {
      order_[i] = order_[i - 1];
      --i;
    }
    order_[i] = static_cast<std::uint32_t>(p);
  }
  // Energy weights above the first point left out: eq. (4) dropped the constant K, and the weights should not
  // depend on it (with K kept, the l weights would be nearly equal and the mean drift towards the centre).
  const double base = kept > static_cast<std::size_t>(l_) ? sum_[order_[static_cast<std::size_t>(l_)]] : 0.0;
  kept = std::min(kept, static_cast<std::size_t>(l_));
  double total = 0;
  vec3 acc{};
  for (std::size_t i = 0; i < kept; ++i) {
    const double w = std::max((sum_[order_[i]] - base) / n_, 0.0);
    acc = acc + w * grid_.points()[order_[i]];
    total += w;
  }
  if (total > 0) {
    estimate = (1.0 / total) * acc;
  } else {
    acc = {};
    for (std::size_t i = 0; i < kept; ++i) acc = acc + grid_.points()[order_[i]];
    estimate = (1.0 / static_cast<double>(kept)) * acc;
  }
}

sector_mapper::sector_mapper(const settings& s, const sphere_grid& grid)
    : num_layers_(static_cast<int>(s.sector_heights_m.size())), num_sectors_(s.sectors),
      num_fields_(static_cast<int>(grid.num_spheres())), alpha_(s.sector_alpha), heights_(s.sector_heights_m) {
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
    if (std::abs(p.z - heights_[static_cast<std::size_t>(i)]) < std::abs(p.z - heights_[static_cast<std::size_t>(layer)]))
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
