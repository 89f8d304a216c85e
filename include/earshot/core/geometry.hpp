// SPDX-License-Identifier: MIT
// The one definition of earshot's coordinate frame (docs/contracts.md "Coordinate frame").
// Array frame: metres, origin at the array centre (mean of the microphone positions unless the config says
// otherwise), x forward, y left, z up. azimuth = atan2(y, x) in degrees, (-180, 180];
// elevation = atan2(z, hypot(x, y)) in degrees; distance = Euclidean norm.
// World frame (docs/contracts.md "Robot middleware, several arrays, speech"): an array's pose maps array-frame
// points to the world as R p + t, R = Rz(yaw) Ry(pitch) Rx(roll) (intrinsic z-y'-x'', right-handed, degrees).
// Everything here is real-time safe (no allocation).
#pragma once

#include <array>
#include <cmath>
#include <numbers>

namespace earshot {

struct vec3 {
  double x = 0.0, y = 0.0, z = 0.0;
};

constexpr vec3 operator+(vec3 a, vec3 b) noexcept { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
constexpr vec3 operator-(vec3 a, vec3 b) noexcept { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
constexpr vec3 operator*(double s, vec3 a) noexcept { return {s * a.x, s * a.y, s * a.z}; }
constexpr vec3 operator*(vec3 a, double s) noexcept { return s * a; }
constexpr double dot(vec3 a, vec3 b) noexcept { return a.x * b.x + a.y * b.y + a.z * b.z; }
constexpr vec3 cross(vec3 a, vec3 b) noexcept {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm(vec3 a) noexcept { return std::sqrt(dot(a, a)); }
inline vec3 normalized(vec3 a) noexcept {
  const double n = norm(a);
  return n > 0.0 ? (1.0 / n) * a : vec3{};
}

constexpr double rad_to_deg(double r) noexcept { return r * 180.0 / std::numbers::pi; }
constexpr double deg_to_rad(double d) noexcept { return d * std::numbers::pi / 180.0; }

/// Azimuth in degrees, (-180, 180]: atan2(y, x).
inline double azimuth_deg(vec3 p) noexcept {
  double a = rad_to_deg(std::atan2(p.y, p.x));
  if (a <= -180.0) a += 360.0;
  return a;
}
/// Elevation in degrees, [-90, 90]: atan2(z, hypot(x, y)).
inline double elevation_deg(vec3 p) noexcept { return rad_to_deg(std::atan2(p.z, std::hypot(p.x, p.y))); }

/// Point from azimuth, elevation (degrees) and distance (m).
inline vec3 from_spherical_deg(double azimuth, double elevation, double distance) noexcept {
  const double az = deg_to_rad(azimuth), el = deg_to_rad(elevation);
  return {distance * std::cos(el) * std::cos(az), distance * std::cos(el) * std::sin(az), distance * std::sin(el)};
}

/// Angle between two directions seen from the origin, degrees in [0, 180].
inline double angle_between_deg(vec3 a, vec3 b) noexcept {
  const double na = norm(a), nb = norm(b);
  if (na == 0.0 || nb == 0.0) return 180.0;
  // atan2 form stays accurate for small angles, unlike acos.
  return rad_to_deg(std::atan2(norm(cross(a, b)), dot(a, b)));
}

/// A rigid placement of the array frame in the world: world = rotation * p + translation_m.
struct pose {
  std::array<vec3, 3> rotation{vec3{1, 0, 0}, vec3{0, 1, 0}, vec3{0, 0, 1}};  ///< rows of R
  vec3 translation_m;                                                         ///< t: the array origin in the world

  /// R = Rz(yaw) Ry(pitch) Rx(roll), angles in degrees: yaw about z (positive turns x towards y, as azimuth
  /// does), then pitch about the new y, then roll about the newest x; each turn by the right-hand rule.
  static pose from_euler_deg(vec3 translation_m, double yaw_deg, double pitch_deg, double roll_deg) noexcept {
    const double cy = std::cos(deg_to_rad(yaw_deg)), sy = std::sin(deg_to_rad(yaw_deg));
    const double cp = std::cos(deg_to_rad(pitch_deg)), sp = std::sin(deg_to_rad(pitch_deg));
    const double cr = std::cos(deg_to_rad(roll_deg)), sr = std::sin(deg_to_rad(roll_deg));
    pose out;
    out.rotation = {vec3{cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr},
                    vec3{sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr}, vec3{-sp, cp * sr, cp * cr}};
    out.translation_m = translation_m;
    return out;
  }
  /// An array-frame point (m) in world coordinates (m).
  constexpr vec3 to_world(vec3 p) const noexcept {
    return vec3{dot(rotation[0], p), dot(rotation[1], p), dot(rotation[2], p)} + translation_m;
  }
};

}  // namespace earshot
