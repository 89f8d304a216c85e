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

peak_refiner::peak_refiner(const settings& s, const sphere_grid& grid) : grid_(grid) {
  mics_ = s.mics_array_frame();
  path_resolution_m_ = s.speed_of_sound_m_s * tdoa_resolution_samples / s.sample_rate_hz;
  const auto [lo, hi] = std::minmax_element(grid.radii().begin(), grid.radii().end());
  constexpr int count = 40;
  for (int i = 0; i < count; ++i) radii_.push_back(*lo * std::pow(*hi / *lo, static_cast<double>(i) / (count - 1)));
  for (double r : grid.radii()) radii_.push_back(r);
  std::sort(radii_.begin(), radii_.end());
  // Neighbouring directions of a depth-d icosphere are about 63.4 / 2^d degrees apart.
  const double spacing = 63.4 / std::pow(2.0, std::log2(std::sqrt((grid.points_per_sphere() - 2) / 10.0)));
  step_deg_ = spacing / 4.0;
  u_min_ = 1.0 / *hi;
  u_max_ = 1.0 / *lo;
}

double peak_refiner::inverse_floor(vec3 p) const noexcept {
  // Least squares of the microphones' arrival distances |p - m_i| + c t0 in (two tangent angles, u, c t0),
  // each known to path_resolution_m_ / sqrt(2): the floor is sqrt of the u entry of the inverse normal matrix
  // times that resolution. d|p - m_i| / dq = n_i . dp / dq with n_i the unit vector from m_i to p, and
  // dp/du = -dir / u^2, dp/dangle = e / u (the tangent scale does not change the u entry).
  const double r = norm(p);
  const double wide = u_max_ - u_min_;
  if (!(r > 0) || mics_.size() < 4 || !(path_resolution_m_ > 0)) return wide;
  const vec3 dir = (1.0 / r) * p;
  const vec3 helper = std::abs(dir.z) < 0.9 ? vec3{0, 0, 1} : vec3{1, 0, 0};
  const vec3 e1 = normalized(cross(dir, helper)), e2 = cross(dir, e1);
  double a[4][5] = {};
  for (const vec3& m : mics_) {
    const vec3 d = p - m;
    const double len = norm(d);
    if (!(len > 0)) return wide;
    const vec3 n = (1.0 / len) * d;
    const double row[4] = {r * dot(n, e1), r * dot(n, e2), -r * r * dot(n, dir), 1.0};
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) a[i][j] += row[i] * row[j];
  }
  // Solve A x = e_u (Gauss-Jordan, partial pivoting); the floor's variance is x_u times the per-microphone one.
  a[2][4] = 1.0;
  for (int c = 0; c < 4; ++c) {
    int piv = c;
    for (int k = c + 1; k < 4; ++k)
      if (std::abs(a[k][c]) > std::abs(a[piv][c])) piv = k;
    if (!(std::abs(a[piv][c]) > 1e-12 * std::max(std::abs(a[0][0]), std::abs(a[3][3])))) return wide;
    for (int j = 0; j < 5; ++j) std::swap(a[c][j], a[piv][j]);
    for (int k = 0; k < 4; ++k) {
      if (k == c) continue;
      const double f = a[k][c] / a[c][c];
      for (int j = c; j < 5; ++j) a[k][j] -= f * a[c][j];
    }
  }
  const double var = a[2][4] / a[2][2];
  if (!(var > 0) || !std::isfinite(var)) return wide;
  return std::min(std::sqrt(0.5 * var) * path_resolution_m_, wide);
}

void peak_refiner::distance_interval(const srp_beamformer& beam, vec3 dir, double r, float floor,
                                     refined_peak& out) const noexcept {
  // Walk outwards in u = 1/r from the maximum, in steps of the sampling, while the energy stays above the floor;
  // the edge is placed between the last sample above and the first below by linear interpolation.
  const double u0 = 1.0 / r, step = (u_max_ - u_min_) / (distance_samples - 1);
  const float top = beam.energy_at(r * dir);
  auto edge = [&](double sign) {
    double prev_u = u0;
    float prev_e = top;
    for (int k = 1; k <= distance_samples; ++k) {
      double u = u0 + sign * k * step;
      const bool last = sign < 0 ? u <= u_min_ : u >= u_max_;
      if (last) u = sign < 0 ? u_min_ : u_max_;
      const float e = beam.energy_at((1.0 / u) * dir);
      if (e < floor) {
        const double f = prev_e > e ? (prev_e - floor) / static_cast<double>(prev_e - e) : 0.0;
        return prev_u + std::clamp(f, 0.0, 1.0) * (u - prev_u);
      }
      if (last) return u;
      prev_u = u;
      prev_e = e;
    }
    return prev_u;
  };
  const double lo = edge(-1.0), hi = edge(1.0);
  // At least a quarter of a sample step: the sampling's own resolution. A maximum on the smallest sphere is the
  // grid's edge, not the energy's maximum: in a room, reflections arriving across the array can pull the
  // energy towards the near edge with a narrow interval (measured: frames pinned at 0.35 m with sigmas of
  // 1-2 cm for talkers 2-3 m away), so such a frame says it cannot tell (the grid's whole range of u).
  const bool at_near_edge = u0 >= u_max_ * (1.0 - 1e-9);
  out.inverse_distance_sigma =
      at_near_edge ? u_max_ - u_min_ : std::max({0.5 * (hi - lo), 0.25 * step, inverse_floor(r * dir)});
  out.distance_sigma_m = distance_sigma_from_inverse(u0, out.inverse_distance_sigma, u_min_, u_max_, r);
}

refined_peak peak_refiner::refine(const srp_beamformer& beam, std::size_t peak_index,
                                  float noise_sigma) const noexcept {
  vec3 dir = grid_.directions()[grid_.direction_of(peak_index)];
  double r = grid_.radii()[grid_.sphere_of(peak_index)];
  float best = beam.energy_at(r * dir);
  for (int round = 0; round < 2; ++round) {
    // Direction: two 5 x 5 patches in the tangent plane, the second four times finer.
    for (double step : {step_deg_, step_deg_ / 4.0}) {
      const vec3 helper = std::abs(dir.z) < 0.9 ? vec3{0, 0, 1} : vec3{1, 0, 0};
      const vec3 u = normalized(cross(dir, helper)), v = cross(dir, u);
      const double h = deg_to_rad(step);
      // The patch's 24 energies first (evaluated together), then taken in the same order as one at a time.
      vec3 dirs[24], points[24];
      float e[24];
      int n = 0;
      for (int a = -2; a <= 2; ++a)
        for (int b = -2; b <= 2; ++b) {
          if (a == 0 && b == 0) continue;
          dirs[n] = normalized(dir + (a * h) * u + (b * h) * v);
          points[n] = r * dirs[n];
          ++n;
        }
      beam.energies_at(points, n, e);
      vec3 best_dir = dir;
      for (int k = 0; k < n; ++k)
        if (e[k] > best) best = e[k], best_dir = dirs[k];
      dir = best_dir;
    }
    // Distance along the refined direction.
    for (std::size_t c0 = 0; c0 < radii_.size(); c0 += 24) {
      const int n = static_cast<int>(std::min<std::size_t>(24, radii_.size() - c0));
      vec3 points[24];
      float e[24];
      for (int k = 0; k < n; ++k) points[k] = radii_[c0 + static_cast<std::size_t>(k)] * dir;
      beam.energies_at(points, n, e);
      for (int k = 0; k < n; ++k)
        if (e[k] > best) best = e[k], r = radii_[c0 + static_cast<std::size_t>(k)];
    }
  }
  // Between the candidate distances: the vertex of the parabola in u = 1/r through three energies about the
  // maximum, half a distance sample apart (the energy is close to quadratic in u near its maximum).
  {
    const double u0 = 1.0 / r, h = 0.5 * (u_max_ - u_min_) / (distance_samples - 1);
    if (u0 - h > u_min_ && u0 + h < u_max_) {
      const double em = beam.energy_at((1.0 / (u0 - h)) * dir), ep = beam.energy_at((1.0 / (u0 + h)) * dir);
      const double curve = em - 2.0 * best + ep;
      if (curve < 0 && std::isfinite(curve)) {
        const double u = u0 + std::clamp(0.5 * h * (em - ep) / curve, -h, h);
        const float e = beam.energy_at((1.0 / u) * dir);
        if (e >= best) best = e, r = 1.0 / u;
      }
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
  if (noise_sigma > 0 && std::isfinite(noise_sigma) && std::isfinite(best))
    distance_interval(beam, dir, r, best - static_cast<float>(distance_noise_level) * noise_sigma, out);
  else
    out.inverse_distance_sigma = u_max_ - u_min_, out.distance_sigma_m = 1.0 / u_min_;
  return out;
}

}  // namespace earshot
