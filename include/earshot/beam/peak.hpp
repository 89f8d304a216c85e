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
  /// The distance's uncertainty, measured in inverse distance u = 1/r (1/m, one standard deviation): half the
  /// width of the interval of u, about the maximum along the refined direction, whose energy stays within
  /// distance_noise_level noise sigmas of the maximum (values of u the frame cannot tell apart from it), and at
  /// least the aperture's resolution floor (tdoa_resolution_samples below). The
  /// beamformer's energy along distance is flat when the array sees little wavefront curvature (a far source,
  /// a small aperture, a low SNR), and the interval then reaches the largest sphere. Zero with no noise sigma.
  double inverse_distance_sigma = 0;
  /// The same in metres: distance_sigma_from_inverse (below). A maximum on the smallest sphere is not a
  /// maximum (the energy still rises at the grid's near edge, where no source is modelled): its sigma_u is the
  /// whole grid's range of 1/r, the frame cannot tell.
  double distance_sigma_m = 0;
};

/// One standard deviation in metres of a distance r reported from u = 1/r measured with sigma_u: the larger of
/// the distances from r to the ends of the 1-sigma interval [1 / (u + sigma_u), 1 / (u - sigma_u)], both ends
/// kept within the grid's [1 / u_max, 1 / u_min]. For small sigma_u it is r^2 sigma_u (the first order, a little
/// more on the far side); for a sigma_u near u it reaches the far end, where r^2 sigma_u would stay small and
/// confident; and for an r reported at the interval's near end (reduce/distance_average.cpp) it still reaches the
/// far end. The interval in r is asymmetric; the one number covers its longer side.
inline double distance_sigma_from_inverse(double u, double sigma_u, double u_min, double u_max,
                                          double reported_m) noexcept {
  const double near_u = u + sigma_u < u_max ? u + sigma_u : u_max;
  const double far_u = u - sigma_u > u_min ? u - sigma_u : u_min;
  const double to_near = reported_m - 1.0 / near_u, to_far = 1.0 / far_u - reported_m;
  return to_near > to_far ? to_near : to_far;
}

class srp_beamformer;

class peak_refiner {
 public:
  peak_refiner(const settings& s, const sphere_grid& grid);
  /// How many noise sigmas of energy below the maximum bound the distance interval (inverse_distance_sigma).
  static constexpr double distance_noise_level = 0.07;
  /// The delay resolution (samples) under which no frame resolves the wavefront's curvature: the lag
  /// interpolation and the array's calibration. The floor of inverse_distance_sigma is what that resolution
  /// leaves of u at the frame's position: each microphone's arrival time known to c dt / sqrt(2) (a pair's
  /// difference to c dt), the source's direction, u and the emission time fitted by least squares, the floor
  /// the standard deviation of u (its Cramer-Rao bound). For an array spread in 3D it is about 8 c dt / D^2
  /// (D the aperture); where the geometry hardly sees u (four microphones, some directions of a tetrahedron;
  /// a planar array towards its plane) it is many times that.
  static constexpr double tdoa_resolution_samples = 0.05;
  /// Points, uniform in 1/r from the largest to the smallest sphere, on which the energy along distance is read.
  static constexpr int distance_samples = 48;

  /// `noise_sigma`: the frame's map noise sigma (energy_map::noise_sigma), for the distance's uncertainty.
  refined_peak refine(const srp_beamformer& beam, std::size_t peak_index, float noise_sigma = 0.0f) const noexcept;

 private:
  const sphere_grid& grid_;
  std::vector<double> radii_;     // candidate distances
  double step_deg_;               // first direction step
  double u_min_, u_max_;          // 1 / the largest and 1 / the smallest sphere
  std::vector<vec3> mics_;        // microphone positions (array frame), for the resolution floor
  double path_resolution_m_ = 0;  // c * tdoa_resolution_samples / sample rate: a pair's delay resolution (m)
  // The resolution floor of inverse_distance_sigma (1/m) for a source at p: the array's geometry at p.
  double inverse_floor(vec3 p) const noexcept;
  // The interval of 1/r about the maximum at distance r along dir whose energy is at least `floor`.
  void distance_interval(const srp_beamformer& beam, vec3 dir, double r, float floor, refined_peak& out) const noexcept;
};

}  // namespace earshot
