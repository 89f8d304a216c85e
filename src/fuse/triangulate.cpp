// SPDX-License-Identifier: MIT
// Weighted least squares of bearing rays in information form (fuse/triangulate.hpp).
#include "earshot/fuse/triangulate.hpp"

#include <algorithm>
#include <cmath>

namespace earshot::fuse {

double mat3::det() const noexcept {
  return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
}

bool mat3::inverse(mat3& out) const noexcept {
  const double d = det();
  double scale = 0.0;
  for (double v : m) scale = std::max(scale, std::abs(v));
  if (!(scale > 0.0) || !std::isfinite(d) || std::abs(d) <= 1e-12 * scale * scale * scale) return false;
  const double k = 1.0 / d;
  out.m = {k * (m[4] * m[8] - m[5] * m[7]), k * (m[2] * m[7] - m[1] * m[8]), k * (m[1] * m[5] - m[2] * m[4]),
           k * (m[5] * m[6] - m[3] * m[8]), k * (m[0] * m[8] - m[2] * m[6]), k * (m[2] * m[3] - m[0] * m[5]),
           k * (m[3] * m[7] - m[4] * m[6]), k * (m[1] * m[6] - m[0] * m[7]), k * (m[0] * m[4] - m[1] * m[3])};
  return true;
}

vec3 mat3::operator*(vec3 v) const noexcept {
  return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
          m[6] * v.x + m[7] * v.y + m[8] * v.z};
}

mat3& mat3::operator+=(const mat3& o) noexcept {
  for (std::size_t i = 0; i < 9; ++i) m[i] += o.m[i];
  return *this;
}

mat3 mat3::outer(vec3 a, double s) noexcept {
  mat3 r;
  r.m = {s * a.x * a.x, s * a.x * a.y, s * a.x * a.z, s * a.y * a.x, s * a.y * a.y,
         s * a.y * a.z, s * a.z * a.x, s * a.z * a.y, s * a.z * a.z};
  return r;
}

void information::add(const bearing& b, double at_m) noexcept {
  const double sp = std::max(at_m, min_ray_distance_m) * b.sigma_rad;
  const double wp = 1.0 / (sp * sp);
  // (I - d d^T) wp + d d^T wr
  const double wr =
      std::isfinite(b.sigma_range_m) && b.sigma_range_m > 0.0 ? 1.0 / (b.sigma_range_m * b.sigma_range_m) : 0.0;
  mat3 jb = mat3::identity(wp);
  jb += mat3::outer(b.direction, wr - wp);
  j += jb;
  // h = J_b z with z = o + r d: (I - d d^T) o wp + d (d.o + r) wr
  const vec3 o = b.origin;
  const double along = dot(b.direction, o);
  h = h + wp * (o - along * b.direction) + (wr * (along + b.range_m)) * b.direction;
}

void information::add(vec3 mean, const mat3& inv_cov) noexcept {
  j += inv_cov;
  h = h + inv_cov * mean;
}

double residual2(const bearing& b, vec3 x, const mat3* extra) noexcept {
  const vec3 e = x - b.origin;
  const double along = dot(e, b.direction);
  if (along <= 0.0) return std::numeric_limits<double>::infinity();
  const vec3 perp = e - along * b.direction;
  const double sp = std::max(along, min_ray_distance_m) * b.sigma_rad;
  double var_perp = sp * sp;
  double var_range = b.sigma_range_m * b.sigma_range_m;
  if (extra != nullptr) {
    const double along_var = extra->quad(b.direction);
    var_perp += std::max(0.0, extra->trace() - along_var) / 2.0;
    var_range += along_var;
  }
  double r2 = dot(perp, perp) / var_perp;
  if (std::isfinite(b.sigma_range_m) && b.sigma_range_m > 0.0)
    r2 += (along - b.range_m) * (along - b.range_m) / var_range;
  return r2;
}

estimate triangulate(const std::vector<bearing>& rays, const information* prior, int iterations) {
  estimate out;
  if (rays.empty() && prior == nullptr) return out;
  // First distances: the arrays' own (or the prior's mean when there is one).
  std::vector<double> at(rays.size());
  vec3 prior_mean;
  mat3 prior_cov;
  const bool have_prior = prior != nullptr && prior->j.inverse(prior_cov);
  if (have_prior) prior_mean = prior_cov * prior->h;
  for (std::size_t i = 0; i < rays.size(); ++i)
    at[i] = have_prior ? dot(prior_mean - rays[i].origin, rays[i].direction) : rays[i].range_m;
  for (int it = 0; it < std::max(1, iterations); ++it) {
    information info;
    if (prior != nullptr) info = *prior;
    for (std::size_t i = 0; i < rays.size(); ++i) info.add(rays[i], at[i]);
    mat3 cov;
    if (!info.j.inverse(cov)) return out;
    out.position = cov * info.h;
    out.covariance = cov;
    for (std::size_t i = 0; i < rays.size(); ++i) at[i] = dot(out.position - rays[i].origin, rays[i].direction);
  }
  out.ok = true;
  out.chi2 = 0.0;
  for (const auto& r : rays) {
    const double r2 = residual2(r, out.position);
    if (!std::isfinite(r2)) out.ok = false;
    out.chi2 += r2;
  }
  out.sigma_m = std::sqrt(std::max(0.0, out.covariance.trace()));
  return out;
}

}  // namespace earshot::fuse
