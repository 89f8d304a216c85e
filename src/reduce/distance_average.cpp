// SPDX-License-Identifier: MIT
#include "earshot/reduce/distance_average.hpp"

#include <algorithm>
#include <cmath>

#include "earshot/beam/peak.hpp"

namespace earshot {

namespace {
constexpr double student_dof = 3.0;  // the robust combination's Student-t degrees of freedom
constexpr int iterations = 4;
constexpr double mad_to_sigma = 1.4826;  // a Gaussian's sigma / its median absolute deviation
}  // namespace

distance_average::distance_average(const settings& s, double r_min, double r_max)
    : ring_(static_cast<std::size_t>(std::max(s.average_frames, 1))),
      used_(ring_.size()),
      u_min_(1.0 / r_max),
      u_max_(1.0 / r_min),
      overlap_(std::max(1.0, static_cast<double>(s.frame_samples) / std::max(s.hop_samples, 1))) {}

void distance_average::clear() noexcept {
  next_ = 0;
  seen_ = 0;
}

double distance_average::weighted_median(std::size_t count, bool of_deviation, double centre) noexcept {
  // Insertion sort of (value, weight) by value: count is the window (tens of frames).
  for (std::size_t i = 0; i < count; ++i) used_[i].key = of_deviation ? std::abs(used_[i].u - centre) : used_[i].u;
  for (std::size_t i = 1; i < count; ++i)
    for (std::size_t j = i; j > 0 && used_[j - 1].key > used_[j].key; --j) std::swap(used_[j - 1], used_[j]);
  double total = 0;
  for (std::size_t i = 0; i < count; ++i) total += used_[i].w;
  double acc = 0;
  for (std::size_t i = 0; i < count; ++i) {
    acc += used_[i].w;
    if (acc >= 0.5 * total) return used_[i].key;
  }
  return count > 0 ? used_[count - 1].key : 0.0;
}

distance_result distance_average::process(double distance_m, double inverse_sigma, bool active, int window) noexcept {
  const int n = static_cast<int>(ring_.size());
  distance_result out;
  out.distance_m = 1.0 / u_min_;
  out.inverse_sigma = u_max_ - u_min_;
  out.sigma_m = 1.0 / u_min_;
  if (n == 0) return out;
  entry& e = ring_[static_cast<std::size_t>(next_)];
  const double sigma = std::max(inverse_sigma, 1e-6 * (u_max_ - u_min_));
  e.u = std::clamp(distance_m > 0 ? 1.0 / distance_m : u_min_, u_min_, u_max_);
  e.w = std::isfinite(sigma) ? 1.0 / (sigma * sigma) : 0.0;
  e.active = active;
  next_ = (next_ + 1) % n;
  seen_ = std::min(seen_ + 1, n);
  const int count = std::clamp(window, 1, seen_);
  bool any_active = false;
  for (int k = 1; k <= count; ++k) any_active |= ring_[static_cast<std::size_t>((next_ - k + n) % n)].active;
  std::size_t used = 0;
  for (int k = 1; k <= count; ++k) {
    const entry& f = ring_[static_cast<std::size_t>((next_ - k + n) % n)];
    if ((any_active && !f.active) || f.w <= 0) continue;
    used_[used++] = f;
  }
  if (used == 0) return out;
  // Start at the weighted median, with the frames' scatter about it (their weighted median absolute
  // deviation): a frame's variance is its own plus that scatter, which the frames' sigmas do not see (the
  // reflections of a room move neighbouring frames' maxima alike).
  double u = weighted_median(used, false, 0.0);
  const double scatter = mad_to_sigma * weighted_median(used, true, u);
  double sum_a = 0;
  for (int it = 0; it < iterations; ++it) {
    double sa = 0, sau = 0;
    for (std::size_t i = 0; i < used; ++i) {
      const double v = 1.0 / used_[i].w + scatter * scatter;
      const double z2 = (used_[i].u - u) * (used_[i].u - u) / v;
      const double a = (student_dof + 1.0) / (student_dof + z2) / v;  // Student-t: far frames weigh less
      sa += a;
      sau += a * used_[i].u;
    }
    if (!(sa > 0)) break;
    u = sau / sa;
    sum_a = sa;
  }
  if (!(sum_a > 0)) return out;
  out.measured = true;
  u = std::clamp(u, u_min_, u_max_);
  // No shrinking by the number of frames: the frames of a window hear one source through one array in one
  // room, and their errors do not average out (measured: in free field the combination's error is the single
  // frames' error). The variance is that of a typical frame, used / sum(a): the harmonic mean of the v_i.
  const double var_u = static_cast<double>(used) / sum_a;
  out.inverse_sigma = std::sqrt(var_u);
  // Where the frames cannot tell (sigma_u above half of u: the distance's 1-sigma interval spans more than a
  // factor of three), the distance is the interval's near end, 1 / (u + sigma_u): reverberation flattens the
  // wavefront a room's far source shows (its diffuse part is the same from every distance), so an unresolved
  // combination lies farther than the source, and the near end is both the likelier place and the safer one
  // for a robot (docs/decisions.md "Distance and its uncertainty"). The sigma reaches from the reported
  // distance to the interval's far end (distance_sigma_from_inverse, beam/peak.hpp). Measured on two sets of room
  // scenes (RT60 0.3-0.5 s, 1-3 m, roman.conf): median estimate error 1.40 -> 0.47 m and 0.46 -> 0.34 m,
  // unchanged at 1 m and in free field, where the sigma is far below half of u.
  const double reported = out.inverse_sigma > 0.5 * u ? 1.0 / std::min(u + out.inverse_sigma, u_max_) : 1.0 / u;
  out.sigma_m = distance_sigma_from_inverse(u, out.inverse_sigma, u_min_, u_max_, reported);
  out.distance_m = reported;
  return out;
}

}  // namespace earshot
