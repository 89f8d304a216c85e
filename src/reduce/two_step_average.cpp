// SPDX-License-Identifier: MIT
#include "earshot/reduce/two_step_average.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace earshot {

two_step_average::two_step_average(const settings& s, const sphere_grid& grid)
    : grid_(grid),
      fold_(s.mics_array_frame(), s.hemisphere),
      n_(s.average_frames),
      l_(std::min<int>(s.average_points, static_cast<int>(grid.num_points()))),
      width_(grid.num_points()),
      history_(static_cast<std::size_t>(n_) * width_, 0.0f),
      sum_(width_, 0.0),
      order_(grid.num_points()),
      best_(grid.num_points()),
      same_place_cos_(std::cos(deg_to_rad(jump_angle_deg))) {}

two_step_average::two_step_average(const settings& s, const sphere_grid& grid, std::size_t row_values)
    : grid_(grid),
      fold_(s.mics_array_frame(), s.hemisphere),
      n_(s.average_frames),
      l_(std::min<int>(s.average_points, static_cast<int>(grid.num_points()))),
      width_(row_values),
      history_(static_cast<std::size_t>(n_) * width_, 0.0f),
      sum_(width_, 0.0),
      sum_rows_(width_, 0.0f),
      hits_(std::min(grid.num_points(), static_cast<std::size_t>(l_) + 1)),
      order_(hits_.size()),
      best_(hits_.size()),
      same_place_cos_(std::cos(deg_to_rad(jump_angle_deg))) {}

bool two_step_average::add(const float* values, float scale, vec3 strongest, const activity_result& act) noexcept {
  float* slot = history_.data() + static_cast<std::size_t>(next_) * width_;
  const bool full = window_ == n_;  // then the slot holds the frame that leaves the window
  for (std::size_t p = 0; p < width_; ++p) {
    const float v = values[p] * scale;
    sum_[p] += static_cast<double>(v) - (full ? slot[p] : 0.0f);
    slot[p] = v;
  }
  if (act.active) recent_[static_cast<std::size_t>(active_count_++ % jump_frames)] = {strongest, frames_};
  ++frames_;
  next_ = (next_ + 1) % n_;
  window_ = std::min(window_ + 1, n_);
  // Once per window, recompute the running sum exactly so float/double round-off cannot drift.
  if (++since_exact_ >= n_) recompute_sum();
  return window_ >= n_ || restarts_ > 0;  // a short window only after a restart, or before n frames
}

void two_step_average::recompute_sum() noexcept {
  std::fill(sum_.begin(), sum_.end(), 0.0);
  for (int k = 1; k <= window_; ++k) {
    const std::size_t f = static_cast<std::size_t>((next_ - k + n_) % n_);
    for (std::size_t p = 0; p < width_; ++p) sum_[p] += history_[f * width_ + p];
  }
  since_exact_ = 0;
}

std::size_t two_step_average::nearest_point(vec3 direction) const noexcept {
  std::size_t best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  const auto& pts = grid_.points();
  for (std::size_t p = 0; p < pts.size(); ++p) {
    const vec3 d = fold_.apply(pts[p]) - direction;
    const double d2 = dot(d, d);
    if (d2 < best_d) {
      best_d = d2;
      best = p;
    }
  }
  return best;
}

double two_step_average::frame_energy(const lag_search* search, std::size_t slot, std::size_t p) const noexcept {
  const float* row = history_.data() + slot * width_;
  return search != nullptr ? static_cast<double>(search->energy(row, p)) : static_cast<double>(row[p]);
}

double two_step_average::point_energy(const lag_search* search, std::size_t p, int from, int to) const noexcept {
  double e = 0;
  for (int k = from; k < to; ++k) e += frame_energy(search, static_cast<std::size_t>((next_ - k + n_) % n_), p);
  return to > from ? e / (to - from) : 0.0;
}

double two_step_average::recent_energy(const lag_search* search, std::size_t p) const noexcept {
  double e = 0;
  for (const recent_frame& r : recent_) e += frame_energy(search, static_cast<std::size_t>(r.frame % n_), p);
  return e / jump_frames;
}

int two_step_average::jump_span(vec3 estimate, const lag_search* search) const noexcept {
  if (n_ <= jump_frames || active_count_ < jump_frames) return 0;
  const recent_frame& newest = recent_[static_cast<std::size_t>((active_count_ - 1) % jump_frames)];
  const recent_frame& oldest = recent_[static_cast<std::size_t>(active_count_ % jump_frames)];
  const auto span = static_cast<int>(frames_ - oldest.frame);  // frames from the oldest of them to now
  if (newest.frame != frames_ - 1 || span > jump_span_frames || span >= window_) return 0;
  for (const recent_frame& r : recent_)
    if (angle_between_deg(r.strongest, newest.strongest) > jump_spread_deg ||
        angle_between_deg(r.strongest, estimate) <= jump_angle_deg)
      return 0;
  // Where the source went: louder there in those frames than in the window's frames before them (it was not
  // sounding there before, as a steady fan heard in a talker's pauses was); where it was (the window's best
  // point): quieter.
  const std::size_t to = nearest_point(newest.strongest), from = order_[0];
  const double to_before = point_energy(search, to, span + 1, window_ + 1);
  const double from_before = point_energy(search, from, span + 1, window_ + 1);
  if (recent_energy(search, to) >= jump_new_ratio * std::max(to_before, 0.0) &&
      recent_energy(search, from) <= from_before)
    return span;
  return 0;
}

bool two_step_average::restart_if_jumped(vec3 estimate, const lag_search* search) noexcept {
  const int span = jump_span(estimate, search);
  if (span == 0) return false;
  window_ = span;
  ++restarts_;
  recompute_sum();
  return true;
}

void two_step_average::process(const energy_map& map, vec3 strongest, const activity_result& act, bool& has_estimate,
                               vec3& estimate) noexcept {
  has_estimate = add(map.values.data(), 1.0f, strongest, act);
  if (!has_estimate) return;
  estimate = map_estimate();
  if (restart_if_jumped(estimate, nullptr)) estimate = map_estimate();
}

vec3 two_step_average::map_estimate() noexcept {
  // The l best points and the first one left out: one pass keeping a small sorted list (l is small), far
  // cheaper than sorting all points.
  const std::size_t points = grid_.num_points();
  const std::size_t cap = std::min(points, static_cast<std::size_t>(l_) + 1);
  std::size_t kept = 0;
  for (std::size_t p = 0; p < points; ++p) {
    const double v = sum_[p];
    if (kept == cap && v <= best_[kept - 1]) continue;
    std::size_t i = kept < cap ? kept++ : kept - 1;
    while (i > 0 && best_[i - 1] < v) {
      order_[i] = order_[i - 1];
      best_[i] = best_[i - 1];
      --i;
    }
    order_[i] = static_cast<std::uint32_t>(p);
    best_[i] = v;
  }
  return weighted_mean(kept);
}

void two_step_average::process(const float* rows, float scale, lag_search& search, vec3 strongest,
                               const activity_result& act, bool& has_estimate, vec3& estimate) noexcept {
  has_estimate = add(rows, scale, strongest, act);
  if (!has_estimate) return;
  estimate = rows_estimate(search);
  if (restart_if_jumped(estimate, &search)) estimate = rows_estimate(search);
}

vec3 two_step_average::rows_estimate(lag_search& search) noexcept {
  for (std::size_t t = 0; t < width_; ++t) sum_rows_[t] = static_cast<float>(sum_[t]);
  const auto kept =
      static_cast<std::size_t>(search.best(sum_rows_.data(), static_cast<int>(hits_.size()), hits_.data()));
  for (std::size_t i = 0; i < kept; ++i) {
    order_[i] = hits_[i].index;
    best_[i] = hits_[i].energy;
  }
  return weighted_mean(kept);
}

std::size_t two_step_average::keep_best_maximum(std::size_t kept) noexcept {
  // Best first: a point stays when it lies within jump_angle_deg of the best one (what a restart calls the same
  // place), so a second maximum, another talker or a fan, does not pull the mean to a place between them.
  std::size_t out = 0;
  vec3 first{};
  for (std::size_t i = 0; i < kept; ++i) {
    const vec3 d = normalized(fold_.apply(grid_.points()[order_[i]]));
    if (out == 0)
      first = d;
    else if (dot(d, first) < same_place_cos_)
      continue;
    order_[out] = order_[i];
    best_[out] = best_[i];
    ++out;
  }
  return out;
}

vec3 two_step_average::weighted_mean(std::size_t kept) noexcept {
  // Each point in the half a flat or straight array reports (core/fold.hpp): the best points of a line array
  // lie on a circle about it, whose plain mean would be a point on the line. Energy weights above the first
  // point left out: eq. (4) dropped the constant K, and the weights should not
  // depend on it (with K kept, the l weights would be nearly equal and the mean drift towards the centre).
  const double base = kept > static_cast<std::size_t>(l_) ? best_[static_cast<std::size_t>(l_)] : 0.0;
  kept = keep_best_maximum(std::min(kept, static_cast<std::size_t>(l_)));
  double total = 0;
  vec3 acc{};
  for (std::size_t i = 0; i < kept; ++i) {
    const double w = std::max(best_[i] - base, 0.0);  // a common 1 / window cancels
    acc = acc + w * fold_.apply(grid_.points()[order_[i]]);
    total += w;
  }
  if (total > 0) return (1.0 / total) * acc;
  acc = {};
  for (std::size_t i = 0; i < kept; ++i) acc = acc + fold_.apply(grid_.points()[order_[i]]);
  return (1.0 / static_cast<double>(kept)) * acc;
}

}  // namespace earshot
