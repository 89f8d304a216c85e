// SPDX-License-Identifier: MIT
// The fused tracker (fuse/fuser.hpp): keep, join, pair, update, drop.
#include "earshot/fuse/fuser.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

namespace earshot::fuse {

namespace {

constexpr double inf = std::numeric_limits<double>::infinity();
/// A track not seen this long starts its scatter afresh.
constexpr double scatter_reset_s = 1.0;
/// A track's direction moving more than this from one frame to the next is a jump (an id switch of the array),
/// not scatter: its scatter starts afresh.
constexpr double scatter_jump_deg = 10.0;
/// Exhaustive pairing up to this many candidate pairs; beyond, greedy by cost.
constexpr std::size_t max_exhaustive_pairs = 36;

struct entry {
  std::size_t frame = 0;
  const observation* o = nullptr;
  bearing b;
  bool used = false;
};

/// Per row its column or -1, minimising the summed cost plus `unassigned` per row left without one.
std::vector<int> pair_up(const std::vector<std::vector<double>>& cost, std::size_t cols, double unassigned) {
  const std::size_t rows = cost.size();
  std::vector<int> best(rows, -1), current(rows, -1);
  if (rows * cols > max_exhaustive_pairs) {
    std::vector<std::pair<double, std::pair<std::size_t, std::size_t>>> all;
    for (std::size_t r = 0; r < rows; ++r)
      for (std::size_t c = 0; c < cols; ++c)
        if (cost[r][c] < unassigned) all.push_back({cost[r][c], {r, c}});
    std::sort(all.begin(), all.end());
    std::vector<char> col_used(cols, 0);
    for (const auto& [v, rc] : all)
      if (best[rc.first] < 0 && !col_used[rc.second]) {
        best[rc.first] = static_cast<int>(rc.second);
        col_used[rc.second] = 1;
      }
    return best;
  }
  double best_total = inf;
  std::vector<char> col_used(cols, 0);
  std::function<void(std::size_t, double)> search = [&](std::size_t r, double total) {
    if (total >= best_total) return;
    if (r == rows) {
      best_total = total;
      best = current;
      return;
    }
    for (std::size_t c = 0; c < cols; ++c) {
      if (col_used[c] || !(cost[r][c] < unassigned)) continue;
      col_used[c] = 1;
      current[r] = static_cast<int>(c);
      search(r + 1, total + cost[r][c]);
      col_used[c] = 0;
    }
    current[r] = -1;
    search(r + 1, total + unassigned);
  };
  search(0, 0.0);
  return best;
}

}  // namespace

bearing fuser::to_bearing(const std::string& array, const observation& o, double t_s) {
  scatter& s = scatter_[{array, o.track_id}];
  const vec3 d = normalized(o.direction);
  if (s.t_s <= 0.0 || t_s - s.t_s > scatter_reset_s || norm(s.mean) == 0.0) {
    s.mean = d;
    s.var_rad2 = 0.0;
  } else if (const double a = deg_to_rad(angle_between_deg(d, s.mean)); a > deg_to_rad(scatter_jump_deg)) {
    s.mean = d;  // a jump, not scatter: the array's id now names another source (its own id switch)
    s.var_rad2 = 0.0;
  } else {
    s.var_rad2 = (1.0 - opt_.scatter_alpha) * s.var_rad2 + opt_.scatter_alpha * a * a;
    s.mean = (1.0 - opt_.scatter_alpha) * s.mean + opt_.scatter_alpha * d;
  }
  const bool fresh = s.t_s <= 0.0 || t_s - s.t_s > scatter_reset_s;
  s.t_s = std::max(t_s, 1e-9);
  // A track first seen coasting counts from now: nothing tells how long it has coasted.
  if (o.activity >= 0.5 || fresh) s.active_t_s = t_s;
  const double floor_rad = deg_to_rad(opt_.direction_sigma_deg);
  const double coast_rad = deg_to_rad(opt_.coast_sigma_deg_per_s) * std::max(0.0, t_s - s.active_t_s);
  bearing b;
  b.origin = o.origin;
  b.direction = d;
  b.sigma_rad = std::sqrt(floor_rad * floor_rad + s.var_rad2 + coast_rad * coast_rad);
  b.range_m = o.range_m;
  b.sigma_range_m = std::max(opt_.range_sigma_min_m, opt_.range_sigma_fraction * o.range_m);
  return b;
}

std::vector<fused_source> fuser::step(double t_s, const std::vector<array_observations>& frames, int num_live) {
  std::vector<entry> obs;
  for (std::size_t f = 0; f < frames.size(); ++f)
    for (const auto& o : frames[f].tracks) obs.push_back({f, &o, to_bearing(frames[f].array, o, t_s), false});
  auto frame_of = [&](const std::string& array) -> std::ptrdiff_t {
    for (std::size_t f = 0; f < frames.size(); ++f)
      if (frames[f].array == array) return static_cast<std::ptrdiff_t>(f);
    return -1;
  };

  // Predictions.
  std::vector<vec3> xp(tracks_.size());
  std::vector<mat3> pp(tracks_.size());
  for (std::size_t k = 0; k < tracks_.size(); ++k) {
    const double dt = std::max(0.0, t_s - tracks_[k].t_s);
    xp[k] = tracks_[k].x + dt * tracks_[k].v;
    pp[k] = tracks_[k].p;
    pp[k] += mat3::identity(opt_.process_noise_m2_per_s * dt);
  }
  std::vector<std::vector<std::size_t>> assigned(tracks_.size());
  auto has_array = [&](std::size_t k, std::size_t frame) {
    return std::any_of(assigned[k].begin(), assigned[k].end(), [&](std::size_t i) { return obs[i].frame == frame; });
  };

  // 1. Keep the array tracks a source already has, while their rays stay near it.
  for (std::size_t k = 0; k < tracks_.size(); ++k) {
    for (auto it = tracks_[k].members.begin(); it != tracks_[k].members.end();) {
      const std::ptrdiff_t f = frame_of(it->first);
      if (f < 0) {  // the array is not in this step: keep the link for when it comes back
        ++it;
        continue;
      }
      std::ptrdiff_t found = -1;
      for (std::size_t i = 0; i < obs.size(); ++i)
        if (obs[i].frame == static_cast<std::size_t>(f) && obs[i].o->track_id == it->second)
          found = static_cast<std::ptrdiff_t>(i);
      if (found >= 0 && !obs[static_cast<std::size_t>(found)].used &&
          residual2(obs[static_cast<std::size_t>(found)].b, xp[k], &pp[k]) < opt_.keep_gate * opt_.keep_gate) {
        obs[static_cast<std::size_t>(found)].used = true;
        assigned[k].push_back(static_cast<std::size_t>(found));
        ++it;
      } else {
        it = tracks_[k].members.erase(it);
      }
    }
  }

  // 2. Other tracks join the source their ray passes closest, one track per array per source.
  std::vector<std::pair<double, std::pair<std::size_t, std::size_t>>> joins;
  for (std::size_t k = 0; k < tracks_.size(); ++k)
    for (std::size_t i = 0; i < obs.size(); ++i) {
      if (obs[i].used) continue;
      const double r2 = residual2(obs[i].b, xp[k], &pp[k]);
      if (r2 < opt_.gate * opt_.gate) joins.push_back({r2, {k, i}});
    }
  std::sort(joins.begin(), joins.end());
  for (const auto& [r2, ki] : joins) {
    const auto [k, i] = ki;
    if (obs[i].used || has_array(k, obs[i].frame)) continue;
    obs[i].used = true;
    assigned[k].push_back(i);
  }

  // 2b. Ghosts. Two sources each seen by one array only (A by the first, B by the second) leave two rays, the
  // second array's towards A and the first's towards B, that cross at a point where no source is: a source made
  // there explains them with no residual, and once made it keeps them. When every ray of a source passes within
  // the gate of another source that lacks that ray's array, one different source per ray, the sources that
  // remain explain the same rays with one source fewer: the rays move there and the source left without rays
  // ends (docs/fuse.md "Ghosts").
  for (std::size_t g = 0; g < tracks_.size(); ++g) {
    if (assigned[g].size() < 2) continue;
    std::vector<std::size_t> target(assigned[g].size(), tracks_.size());
    bool all = true;
    for (std::size_t m = 0; m < assigned[g].size() && all; ++m) {
      const std::size_t i = assigned[g][m];
      double best = opt_.gate * opt_.gate;
      for (std::size_t k = 0; k < tracks_.size(); ++k) {
        if (k == g || has_array(k, obs[i].frame) || !tracks_[k].confirmed ||
            std::find(target.begin(), target.end(), k) != target.end())
          continue;
        const double r2 = residual2(obs[i].b, xp[k], &pp[k]);
        if (r2 < best) {
          best = r2;
          target[m] = k;
        }
      }
      all = target[m] < tracks_.size();
    }
    if (!all) continue;
    for (std::size_t m = 0; m < assigned[g].size(); ++m) assigned[target[m]].push_back(assigned[g][m]);
    assigned[g].clear();
    tracks_[g].members.clear();
  }

  // 3. Update the sources that got rays: least squares of the rays and the prediction.
  for (std::size_t k = 0; k < tracks_.size(); ++k) {
    if (assigned[k].empty()) continue;
    track& tr = tracks_[k];
    std::vector<bearing> rays;
    // A coasting track (activity < 0.5) is its array tracker's prediction, not a measurement: beside a track that
    // measures the source now it only repeats what the source's own prediction already holds, and counted every
    // step it pulls the source along its drift (docs/fuse.md "Coasting tracks"). It stays a member either way.
    const bool any_active = std::any_of(assigned[k].begin(), assigned[k].end(),
                                        [&](std::size_t i) { return obs[i].o->activity >= 0.5; });
    for (std::size_t i : assigned[k])
      if (opt_.coasting_rays_beside_active || !any_active || obs[i].o->activity >= 0.5) rays.push_back(obs[i].b);
    // One ray: the distance along it comes from the prediction, not from the array's own (biased) distance.
    if (rays.size() == 1) rays[0].sigma_range_m = inf;
    mat3 inv;
    information prior;
    if (pp[k].inverse(inv)) prior.add(xp[k], inv);
    estimate e = triangulate(rays, &prior);
    if (!e.ok) continue;
    if (rays.size() == 1) {
      // A direction alone: the source keeps the predicted distance from that array (pulling it onto each new,
      // noisy ray would otherwise walk it towards the array).
      const double r_pred = norm(xp[k] - rays[0].origin);
      e.position = rays[0].origin + r_pred * normalized(e.position - rays[0].origin);
    }
    // Velocity (only with constant_velocity, off by default: docs/fuse.md "Prediction") from the displacement over
    // the last window, only while two or more arrays fix the position: along a single ray the position is held by
    // the prediction alone, and a velocity learnt from it would run away.
    if (opt_.constant_velocity && rays.size() >= 2) {
      tr.history.push_back({t_s, e.position});
      while (tr.history.size() > 2 && t_s - tr.history[1].first >= opt_.velocity_window_s)
        tr.history.erase(tr.history.begin());
      const double span = t_s - tr.history.front().first;
      if (span >= opt_.velocity_window_s / 2.0) {
        vec3 v = (1.0 / span) * (e.position - tr.history.front().second);
        const double speed = norm(v);
        if (speed > opt_.max_speed_m_s) v = (opt_.max_speed_m_s / speed) * v;
        tr.v = v;
      }
    } else {
      tr.history.clear();
      tr.v = 0.9 * tr.v;
    }
    tr.x = e.position;
    tr.p = e.covariance;
    tr.t_s = t_s;
    ++tr.updates;
    if (tr.updates >= opt_.confirm_steps) tr.confirmed = true;
    for (std::size_t i : assigned[k]) {
      const std::string& array = frames[obs[i].frame].array;
      // One source per array track: another source that still lists it lets it go.
      for (auto& other : tracks_)
        if (&other != &tr) {
          const auto m = other.members.find(array);
          if (m != other.members.end() && m->second == obs[i].o->track_id) other.members.erase(m);
        }
      tr.members[array] = obs[i].o->track_id;
    }
  }

  // 4. New sources: the remaining tracks paired across arrays.
  auto far_from_sources = [&](vec3 x) {
    for (std::size_t k = 0; k < tracks_.size(); ++k)
      if (norm(x - (assigned[k].empty() ? xp[k] : tracks_[k].x)) < opt_.min_separation_m) return false;
    return true;
  };
  auto start = [&](const std::vector<std::size_t>& members, const estimate& e) {
    track tr;
    tr.id = next_id_++;
    tr.x = e.position;
    tr.p = e.covariance;
    tr.t_s = t_s;
    tr.updates = 1;
    tr.history.push_back({t_s, e.position});
    tr.confirmed = tr.updates >= opt_.confirm_steps;
    for (std::size_t i : members) {
      tr.members[frames[obs[i].frame].array] = obs[i].o->track_id;
      obs[i].used = true;
    }
    tracks_.push_back(std::move(tr));
    assigned.push_back(members);
  };
  auto within_range = [&](const estimate& e, const std::vector<bearing>& rays) {
    for (const auto& b : rays)
      if (norm(e.position - b.origin) > opt_.max_range_m) return false;
    return true;
  };
  for (std::size_t fa = 0; fa < frames.size(); ++fa)
    for (std::size_t fb = fa + 1; fb < frames.size(); ++fb) {
      std::vector<std::size_t> ra, cb;
      for (std::size_t i = 0; i < obs.size(); ++i) {
        if (obs[i].used) continue;
        if (obs[i].frame == fa) ra.push_back(i);
        if (obs[i].frame == fb) cb.push_back(i);
      }
      if (ra.empty() || cb.empty()) continue;
      std::vector<std::vector<double>> cost(ra.size(), std::vector<double>(cb.size(), inf));
      std::vector<std::vector<estimate>> est(ra.size(), std::vector<estimate>(cb.size()));
      for (std::size_t r = 0; r < ra.size(); ++r)
        for (std::size_t c = 0; c < cb.size(); ++c) {
          const std::vector<bearing> rays{obs[ra[r]].b, obs[cb[c]].b};
          const estimate e = triangulate(rays);
          if (e.ok && within_range(e, rays) && far_from_sources(e.position)) {
            double c2 = e.chi2;
            for (const auto& b : rays) {
              const double along = dot(e.position - b.origin, b.direction);
              if (b.range_m > 0.0 && along > 0.0)
                c2 += std::pow(std::log(along / b.range_m) / opt_.birth_range_sigma_log, 2);
            }
            cost[r][c] = c2;
          }
          est[r][c] = e;
        }
      const std::vector<int> pick = pair_up(cost, cb.size(), opt_.birth_gate2);
      for (std::size_t r = 0; r < ra.size(); ++r) {
        if (pick[r] < 0) continue;
        std::vector<std::size_t> members{ra[r], cb[static_cast<std::size_t>(pick[r])]};
        estimate e = est[r][static_cast<std::size_t>(pick[r])];
        // Further arrays' remaining tracks whose rays pass the new point.
        for (std::size_t fc = fb + 1; fc < frames.size(); ++fc) {
          double best = opt_.gate * opt_.gate;
          std::ptrdiff_t pick_c = -1;
          for (std::size_t i = 0; i < obs.size(); ++i)
            if (!obs[i].used && obs[i].frame == fc) {
              const double r2 = residual2(obs[i].b, e.position, &e.covariance);
              if (r2 < best) {
                best = r2;
                pick_c = static_cast<std::ptrdiff_t>(i);
              }
            }
          if (pick_c >= 0) members.push_back(static_cast<std::size_t>(pick_c));
        }
        if (members.size() > 2) {
          std::vector<bearing> rays;
          for (std::size_t i : members) rays.push_back(obs[i].b);
          const estimate e3 = triangulate(rays);
          if (e3.ok) e = e3;
        }
        start(members, e);
      }
    }
  if (num_live <= 1) {  // one array delivering: its tracks alone may start sources
    for (std::size_t i = 0; i < obs.size(); ++i) {
      if (obs[i].used) continue;
      const estimate e = triangulate({obs[i].b});
      if (e.ok && far_from_sources(e.position)) start({i}, e);
    }
  }

  // 5. Drop the sources not updated for a while; report the confirmed ones updated now.
  std::vector<fused_source> out;
  std::vector<track> kept;
  for (std::size_t k = 0; k < tracks_.size(); ++k) {
    track& tr = tracks_[k];
    if (t_s - tr.t_s > opt_.drop_after_s) continue;
    if (tr.t_s == t_s && tr.confirmed && !assigned[k].empty()) {
      fused_source s;
      s.id = tr.id;
      s.position = tr.x;
      s.sigma_m = std::sqrt(std::max(0.0, tr.p.trace()));
      for (std::size_t i : assigned[k]) {
        s.arrays.push_back(frames[obs[i].frame].array);
        if (obs[i].o->speech) s.speech = std::max(s.speech.value_or(0.0), *obs[i].o->speech);
      }
      std::sort(s.arrays.begin(), s.arrays.end());
      out.push_back(std::move(s));
    }
    kept.push_back(std::move(tr));
  }
  tracks_ = std::move(kept);
  // Scatter of array tracks not seen for a while is forgotten.
  for (auto it = scatter_.begin(); it != scatter_.end();)
    it = t_s - it->second.t_s > 10.0 * scatter_reset_s ? scatter_.erase(it) : std::next(it);
  std::sort(out.begin(), out.end(), [](const fused_source& a, const fused_source& b) { return a.id < b.id; });
  return out;
}

}  // namespace earshot::fuse
