// SPDX-License-Identifier: MIT
// Triangulation of bearing rays (docs/fuse.md): each array that hears a source gives a ray from its origin in the
// world along the source's direction, with a direction uncertainty (degrees) and, weakly, its own distance
// estimate. The position is the weighted least-squares point of the rays: it minimises
//   sum_i |P_i (x - o_i)|^2 / sigma_perp_i^2 + (d_i . (x - o_i) - r_i)^2 / sigma_range_i^2,
// P_i = I - d_i d_i^T, sigma_perp_i = (distance from o_i to x) * sigma_i (radians), solved in information form
// (the normal equations), re-weighted a few times as the distances settle. Its covariance is the inverse of the
// information. Positions in metres, world frame (core/geometry.hpp). Not real-time code (no allocation, though).
#pragma once

#include <array>
#include <limits>
#include <vector>

#include "earshot/core/geometry.hpp"

namespace earshot::fuse {

/// A symmetric 3 x 3 matrix, row-major.
struct mat3 {
  std::array<double, 9> m{};
  static mat3 identity(double s = 1.0) noexcept {
    mat3 r;
    r.m[0] = r.m[4] = r.m[8] = s;
    return r;
  }
  double operator()(int r, int c) const noexcept { return m[static_cast<std::size_t>(3 * r + c)]; }
  double trace() const noexcept { return m[0] + m[4] + m[8]; }
  double det() const noexcept;
  /// false when singular (|det| relative to the scale below 1e-12).
  bool inverse(mat3& out) const noexcept;
  vec3 operator*(vec3 v) const noexcept;
  mat3& operator+=(const mat3& o) noexcept;
  /// a a^T scaled by s
  static mat3 outer(vec3 a, double s) noexcept;
  /// v^T M v
  double quad(vec3 v) const noexcept { return dot(v, (*this) * v); }
};

/// One array's view of a source: a ray in the world.
struct bearing {
  vec3 origin;              ///< the array centre in the world (m)
  vec3 direction;           ///< unit vector towards the source, world frame
  double sigma_rad = 0.05;  ///< direction uncertainty (1 sigma, radians)
  double range_m = 0.0;     ///< the array's own distance estimate (m); used only through sigma_range_m
  double sigma_range_m = std::numeric_limits<double>::infinity();  ///< inf: rays only
};

/// Information (inverse covariance) J and information vector h of a Gaussian in 3-D: mean = J^-1 h.
struct information {
  mat3 j;
  vec3 h;
  /// The bearing's information, its perpendicular sigma taken at distance `at_m` along the ray.
  void add(const bearing& b, double at_m) noexcept;
  /// A Gaussian with mean `mean` and information `inv_cov`.
  void add(vec3 mean, const mat3& inv_cov) noexcept;
};

struct estimate {
  bool ok = false;  ///< false: singular (parallel rays without range) or a ray points away from the point
  vec3 position;
  mat3 covariance;
  double sigma_m = 0.0;  ///< sqrt(trace(covariance)): the RMS position error expected
  double chi2 = 0.0;     ///< sum of the normalised squared residuals of the rays at the solution
};

/// Smallest distance along a ray used for its perpendicular sigma (a source is never closer than this).
constexpr double min_ray_distance_m = 0.3;

/// Normalised squared residual of `b` at x: perpendicular and (when given) range parts; x behind the array:
/// +infinity. `extra` (may be null) is a covariance of x added to the ray's (gating a predicted position).
double residual2(const bearing& b, vec3 x, const mat3* extra = nullptr) noexcept;

/// The weighted least-squares point of the rays (and of `prior` when given: information form, added as is).
/// `iterations` re-weightings of the perpendicular sigmas by the distance to the current solution.
estimate triangulate(const std::vector<bearing>& rays, const information* prior = nullptr, int iterations = 3);

}  // namespace earshot::fuse
