// SPDX-License-Identifier: MIT
// Internal to src/eval: the truth as the scorers use it (a source's position at any time, never interpolated
// across a jump; whether it is active) and quantiles, shared by the scoring of runs (eval.cpp) and of fused lines
// (fused.cpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "earshot/core/geometry.hpp"
#include "earshot/io/run_reader.hpp"

namespace earshot::eval::detail {

/// Quantile q in [0, 1] with linear interpolation between order statistics (sorted input).
inline double quantile_sorted(const std::vector<double>& v, double q) {
  if (v.empty()) return 0;
  const double h = q * static_cast<double>(v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(h));
  if (lo + 1 >= v.size()) return v.back();
  return v[lo] + (h - static_cast<double>(lo)) * (v[lo + 1] - v[lo]);
}

struct truth_source {
  int id = 0;
  std::vector<double> t;
  std::vector<vec3> p;
  std::vector<double> changes;  // sorted
  std::vector<std::pair<double, double>> active;

  bool active_at(double tq) const {
    return std::any_of(active.begin(), active.end(),
                       [tq](const auto& iv) { return iv.first <= tq && tq <= iv.second; });
  }

  /// Linear interpolation between samples, never across a change: a change in (t[i], t[i+1]] splits the pair.
  vec3 position_at(double tq) const {
    if (tq <= t.front()) return p.front();
    if (tq >= t.back()) return p.back();
    const auto it = std::upper_bound(t.begin(), t.end(), tq);
    const std::size_t i = static_cast<std::size_t>(it - t.begin()) - 1;
    const double t0 = t[i], t1 = t[i + 1];
    const auto c = std::upper_bound(changes.begin(), changes.end(), t0);
    if (c != changes.end() && *c <= t1) return tq < *c ? p[i] : p[i + 1];
    if (t1 <= t0) return p[i + 1];
    const double a = (tq - t0) / (t1 - t0);
    return p[i] + a * (p[i + 1] - p[i]);
  }
};

struct truth_data {
  std::vector<truth_source> sources;
  std::vector<double> all_changes;  // sorted, all sources
  std::vector<double> edges;        // sorted, every interval edge of every source
  double duration_s = 0;            // 0 when not given
};

/// The truth as the scorers use it: changes sorted, and the edges of every source's active intervals.
inline truth_data to_truth_data(const io::truth& t) {
  truth_data out;
  out.duration_s = t.duration_s.value_or(0.0);
  for (const io::truth_source& s : t.sources) {
    truth_source src;
    src.id = static_cast<int>(s.id);
    src.t = s.t_s;
    src.p = s.positions_m;
    src.changes = s.changes_s;
    std::sort(src.changes.begin(), src.changes.end());
    src.active = s.active_s;
    out.all_changes.insert(out.all_changes.end(), src.changes.begin(), src.changes.end());
    for (const auto& iv : src.active) {
      out.edges.push_back(iv.first);
      out.edges.push_back(iv.second);
    }
    out.sources.push_back(std::move(src));
  }
  std::sort(out.all_changes.begin(), out.all_changes.end());
  std::sort(out.edges.begin(), out.edges.end());
  return out;
}

}  // namespace earshot::eval::detail
