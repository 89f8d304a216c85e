// SPDX-License-Identifier: MIT
// Scoring for `earshot eval` and `earshot demo`: reads the truth and the run's JSON Lines (io/run_reader.hpp),
// classifies frames as truth-active / truth-silent, and collects direction and distance errors (docs/eval.md).
#include "earshot/eval/eval.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <utility>

#include "assignment.hpp"
#include "earshot/core/error.hpp"
#include "earshot/io/run_reader.hpp"
#include "truth_data.hpp"

namespace earshot::eval {
namespace {

using nlohmann::json;

using detail::to_truth_data;
using detail::truth_data;
using detail::truth_source;

truth_data parse_truth(const json& truth, const options& opt) {
  io::problem_list problems(opt.truth_name);
  const io::truth t = io::read_truth(truth, problems);
  problems.throw_if_any();
  return to_truth_data(t);
}

io::run_output parse_run(std::istream& in, const options& opt) {
  io::problem_list problems(opt.estimates_name);
  io::run_output run = io::read_run(in, problems);
  problems.throw_if_any();
  return run;
}

enum class metric_kind { angle, azimuth, axis };

struct metric {
  metric_kind kind = metric_kind::angle;
  vec3 axis;

  double operator()(vec3 est, vec3 truth) const {
    switch (kind) {
      case metric_kind::azimuth: {
        double d = std::fmod(azimuth_deg(est) - azimuth_deg(truth), 360.0);
        if (d > 180.0) d -= 360.0;
        if (d < -180.0) d += 360.0;
        return std::abs(d);
      }
      case metric_kind::axis:
        return std::abs(angle_between_deg(est, axis) - angle_between_deg(truth, axis));
      case metric_kind::angle:
        break;
    }
    return angle_between_deg(est, truth);
  }
};

metric make_metric(const options& opt, const char* name) {
  const bool axis = norm(opt.line_axis) > 0;
  if (axis && opt.azimuth_only) {
    throw input_error(diagnostic{name, 0, 0, "line_axis", "",
                                 "azimuth_only and line_axis are exclusive; choose one direction error mode"});
  }
  if (axis) return {metric_kind::axis, opt.line_axis};
  if (opt.azimuth_only) return {metric_kind::azimuth, {}};
  return {};
}

const char* metric_name(const metric& m) {
  switch (m.kind) {
    case metric_kind::azimuth:
      return "azimuth";
    case metric_kind::axis:
      return "axis";
    case metric_kind::angle:
      break;
  }
  return "angle";
}

struct windows {
  double peak_s = 0.1;             // window length centred on t
  double estimate_settle_s = 1.0;  // after a change
};

windows effective_windows(const io::run_output& run, const options& opt) {
  windows w;
  if (opt.peak_settle_s >= 0)
    w.peak_s = opt.peak_settle_s;
  else if (run.end.frame_s)
    w.peak_s = *run.end.frame_s;
  if (opt.estimate_settle_s >= 0)
    w.estimate_settle_s = opt.estimate_settle_s;
  else if (run.end.average_n && run.end.hop_s)
    w.estimate_settle_s = *run.end.average_n * *run.end.hop_s + (run.end.frame_s ? *run.end.frame_s / 2 : 0.0);
  return w;
}

/// Whether a sorted list holds a value in [lo, hi].
bool any_in(const std::vector<double>& sorted, double lo, double hi) {
  const auto it = std::lower_bound(sorted.begin(), sorted.end(), lo);
  return it != sorted.end() && *it <= hi;
}

/// Whether a sorted list holds a value in (lo, hi).
bool any_in_open(const std::vector<double>& sorted, double lo, double hi) {
  const auto it = std::upper_bound(sorted.begin(), sorted.end(), lo);
  return it != sorted.end() && *it < hi;
}

struct settle_state {
  bool peak = false, estimate = false;
};

settle_state settled_out(const std::vector<double>& changes, double t, const windows& w) {
  // peak: change in [t - w/2, t + w/2]; estimate: t in [c - w/2, c + settle) <=> c in (t - settle, t + w/2].
  settle_state s;
  s.peak = any_in(changes, t - w.peak_s / 2, t + w.peak_s / 2);
  const auto it = std::upper_bound(changes.begin(), changes.end(), t - w.estimate_settle_s);
  s.estimate = it != changes.end() && *it <= t + w.peak_s / 2;
  return s;
}

std::size_t nearest_radius(const std::vector<double>& radii, double d) {
  std::size_t best = 0;
  for (std::size_t i = 1; i < radii.size(); ++i)
    if (std::abs(radii[i] - d) < std::abs(radii[best] - d)) best = i;
  return best;
}

/// Distance errors of the frames that carry a distance_sigma, with those sigmas.
struct sigma_set {
  std::vector<double> sigma;
  std::size_t within_1 = 0, within_2 = 0;
  void add(const std::optional<double>& s, double err) {
    if (!s) return;
    sigma.push_back(*s);
    within_1 += err <= *s;
    within_2 += err <= 2 * *s;
  }
  distance_coverage summary() const;
};

struct sample_set {
  std::vector<double> deg, dist;
  std::size_t sphere_hits = 0, settle_skipped = 0;
  sigma_set sigmas;

  void add(const io::point& est, vec3 truth, double err_deg, const std::vector<double>& radii) {
    deg.push_back(err_deg);
    const double de = norm(est.p), dt = norm(truth);
    dist.push_back(std::abs(de - dt));
    sigmas.add(est.distance_sigma, std::abs(de - dt));
    if (!radii.empty() && nearest_radius(radii, de) == nearest_radius(radii, dt)) ++sphere_hits;
  }
};

using detail::quantile_sorted;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return quantile_sorted(v, 0.5);
}

distance_coverage sigma_set::summary() const {
  distance_coverage c;
  c.count = sigma.size();
  if (c.count == 0) return c;
  c.median_sigma_m = median(sigma);
  c.within_1_sigma = static_cast<double>(within_1) / static_cast<double>(c.count);
  c.within_2_sigma = static_cast<double>(within_2) / static_cast<double>(c.count);
  return c;
}

error_summary summarize(const sample_set& s, const std::vector<double>& radii) {
  error_summary e;
  e.count = s.deg.size();
  e.settle_skipped = s.settle_skipped;
  e.right_sphere = radii.empty() ? -1.0 : 0.0;
  if (e.count == 0) return e;
  std::vector<double> d = s.deg;
  std::sort(d.begin(), d.end());
  e.median_deg = quantile_sorted(d, 0.5);
  e.p90_deg = quantile_sorted(d, 0.9);
  const auto within = std::count_if(d.begin(), d.end(), [](double x) { return x <= 10.0; });
  const double n = static_cast<double>(e.count);
  e.within_10_deg = static_cast<double>(within) / n;
  e.median_distance_error_m = median(s.dist);
  if (!radii.empty()) e.right_sphere = static_cast<double>(s.sphere_hits) / n;
  e.distance = s.sigmas.summary();
  return e;
}

struct match {
  double err = std::numeric_limits<double>::infinity();
  vec3 truth;
};

/// The candidate source whose truth position gives the smallest direction error.
template <class Sources>
match best_match(const Sources& sources, vec3 est, double t, const metric& m) {
  match best;
  for (const truth_source* s : sources) {
    const vec3 p = s->position_at(t);
    const double e = m(est, p);
    if (e < best.err) best = {e, p};
  }
  return best;
}

/// Scores the frame lines' tracks against the truth sources (eval.hpp track_report, docs/eval.md "Tracks").
track_report score_tracks(const truth_data& td, const io::run_output& run, const options& opt, const windows& w,
                          const metric& m) {
  track_report out;
  out.ospa_cutoff_deg = opt.ospa_cutoff_deg;
  out.ospa_order = opt.ospa_order;
  const std::size_t num_sources = td.sources.size();
  std::vector<std::vector<double>> errors(num_sources), distance_errors(num_sources);
  std::vector<sigma_set> sigmas(num_sources);
  std::vector<std::optional<long long>> last_id(num_sources);
  out.sources.resize(num_sources);
  for (std::size_t s = 0; s < num_sources; ++s) out.sources[s].id = td.sources[s].id;
  std::set<long long> all_ids, assigned_ids, silent_ids;
  std::size_t silent_frames = 0;
  double ospa_sum = 0;
  std::vector<std::size_t> active;
  std::vector<vec3> truth_at;
  std::vector<std::vector<double>> cost, dist;
  for (const io::frame_line& f : run.frames) {
    for (const io::track_point& tr : f.tracks) all_ids.insert(tr.id);
    if (!f.tracks.empty()) ++out.frames_with_tracks;
    active.clear();
    truth_at.clear();
    for (std::size_t s = 0; s < num_sources; ++s)
      if (td.sources[s].active_at(f.t_s)) {
        active.push_back(s);
        truth_at.push_back(td.sources[s].position_at(f.t_s));
      }
    if (active.empty() && !any_in_open(td.edges, f.t_s - opt.silence_margin_s, f.t_s + opt.silence_margin_s)) {
      ++silent_frames;
      for (const io::track_point& tr : f.tracks) silent_ids.insert(tr.id);
    }
    // Errors between the active sources (rows) and the tracks (columns).
    const std::size_t nt = f.tracks.size();
    dist.assign(active.size(), std::vector<double>(nt, 0.0));
    cost.assign(active.size(), std::vector<double>(nt, std::numeric_limits<double>::infinity()));
    for (std::size_t a = 0; a < active.size(); ++a)
      for (std::size_t k = 0; k < nt; ++k) {
        dist[a][k] = m(f.tracks[k].at.p, truth_at[a]);
        if (dist[a][k] <= opt.track_gate_deg) cost[a][k] = dist[a][k];
      }
    ospa_sum += detail::ospa(dist, active.size(), nt, opt.ospa_cutoff_deg, opt.ospa_order);
    ++out.ospa_frames;
    if (active.empty()) continue;
    // As in CLEAR MOT: a source keeps last frame's track while that track is within the gate; the others are
    // assigned most pairs first (an unassigned source costs more than any gated pair), then the smallest total
    // error. Two tracks crossing each other thus do not swap sources on every frame.
    std::vector<int> assign(active.size(), -1);
    std::vector<char> taken(nt, 0);
    for (std::size_t a = 0; a < active.size(); ++a) {
      const auto& last = last_id[active[a]];
      if (!last) continue;
      for (std::size_t k = 0; k < nt; ++k)
        if (!taken[k] && f.tracks[k].id == *last && std::isfinite(cost[a][k])) {
          assign[a] = static_cast<int>(k);
          taken[k] = 1;
        }
    }
    {
      std::vector<std::size_t> rows;
      for (std::size_t a = 0; a < active.size(); ++a)
        if (assign[a] < 0) rows.push_back(a);
      std::vector<std::vector<double>> rest(rows.size(), std::vector<double>(nt));
      for (std::size_t r = 0; r < rows.size(); ++r)
        for (std::size_t k = 0; k < nt; ++k)
          rest[r][k] = taken[k] ? std::numeric_limits<double>::infinity() : cost[rows[r]][k];
      const double unassigned = 1.0 + opt.track_gate_deg * static_cast<double>(active.size() + 1);
      const std::vector<int> got = detail::best_assignment(rest, nt, unassigned);
      for (std::size_t r = 0; r < rows.size(); ++r) assign[rows[r]] = got[r];
    }
    for (std::size_t a = 0; a < active.size(); ++a) {
      const std::size_t s = active[a];
      track_source_score& sc = out.sources[s];
      const bool settling = any_in(td.sources[s].changes, f.t_s - w.peak_s / 2, f.t_s + w.peak_s / 2) ||
                            any_in_open(td.sources[s].changes, f.t_s - opt.track_settle_s, f.t_s);
      if (!settling) ++sc.active_frames;
      if (assign[a] < 0) continue;
      const long long id = f.tracks[static_cast<std::size_t>(assign[a])].id;
      assigned_ids.insert(id);
      if (std::find(sc.track_ids.begin(), sc.track_ids.end(), id) == sc.track_ids.end()) sc.track_ids.push_back(id);
      if (last_id[s] && *last_id[s] != id) ++sc.id_switches;
      last_id[s] = id;
      if (settling) continue;
      ++sc.tracked_frames;
      errors[s].push_back(dist[a][static_cast<std::size_t>(assign[a])]);
      const io::point& at = f.tracks[static_cast<std::size_t>(assign[a])].at;
      const double derr = std::abs(norm(at.p) - norm(truth_at[a]));
      distance_errors[s].push_back(derr);
      sigmas[s].add(at.distance_sigma, derr);
    }
  }
  for (std::size_t s = 0; s < num_sources; ++s) {
    track_source_score& sc = out.sources[s];
    if (sc.active_frames > 0)
      sc.detection_rate = static_cast<double>(sc.tracked_frames) / static_cast<double>(sc.active_frames);
    std::sort(errors[s].begin(), errors[s].end());
    sc.median_deg = quantile_sorted(errors[s], 0.5);
    sc.p90_deg = quantile_sorted(errors[s], 0.9);
    if (!distance_errors[s].empty()) sc.median_distance_error_m = median(distance_errors[s]);
    sc.distance = sigmas[s].summary();
  }
  out.distinct_tracks = all_ids.size();
  for (long long id : all_ids)
    if (assigned_ids.count(id) == 0) ++out.unassigned_tracks;
  for (long long id : silent_ids)
    if (assigned_ids.count(id) == 0) ++out.false_tracks;
  // The hop: from the end line, else the median spacing of the frames.
  double hop = run.end.hop_s.value_or(0.0);
  if (hop <= 0 && run.frames.size() > 1) {
    std::vector<double> d;
    for (std::size_t i = 1; i < run.frames.size(); ++i) d.push_back(run.frames[i].t_s - run.frames[i - 1].t_s);
    hop = median(d);
  }
  out.silent_minutes = static_cast<double>(silent_frames) * std::max(hop, 0.0) / 60.0;
  if (out.silent_minutes > 0) out.false_tracks_per_minute = static_cast<double>(out.false_tracks) / out.silent_minutes;
  if (out.ospa_frames > 0) out.ospa_deg = ospa_sum / static_cast<double>(out.ospa_frames);
  return out;
}

/// evaluate() on an input read and checked.
report score(const truth_data& td, const io::run_output& run, const options& opt, const metric& m) {
  const windows w = effective_windows(run, opt);

  report r;
  r.mode = metric_name(m);
  r.peak_settle_s = w.peak_s;
  r.estimate_settle_s = w.estimate_settle_s;
  r.frames = run.frames.size();
  std::size_t detected = 0, false_active = 0;
  sample_set peak, estimate, refined;
  std::vector<const truth_source*> active;
  for (const io::frame_line& f : run.frames) {
    active.clear();
    for (const auto& s : td.sources)
      if (s.active_at(f.t_s)) active.push_back(&s);
    if (active.empty()) {
      if (!any_in_open(td.edges, f.t_s - opt.silence_margin_s, f.t_s + opt.silence_margin_s)) {
        ++r.truth_silent_frames;
        if (f.active) ++false_active;
      }
      continue;
    }
    ++r.truth_active_frames;
    if (!f.active) continue;
    ++detected;
    const settle_state st = settled_out(td.all_changes, f.t_s, w);
    auto score_point = [&](const std::optional<io::point>& at, bool settling, sample_set& into) {
      if (!at) return;
      if (settling) {
        ++into.settle_skipped;
        return;
      }
      const match b = best_match(active, at->p, f.t_s, m);
      into.add(*at, b.truth, b.err, opt.radii_m);
    };
    score_point(f.peak, st.peak, peak);
    score_point(f.refined, st.peak, refined);
    score_point(f.estimate, st.estimate, estimate);
  }
  if (r.truth_active_frames > 0)
    r.detection_rate = static_cast<double>(detected) / static_cast<double>(r.truth_active_frames);
  if (r.truth_silent_frames > 0)
    r.false_activity = static_cast<double>(false_active) / static_cast<double>(r.truth_silent_frames);
  r.peak = summarize(peak, opt.radii_m);
  r.estimate = summarize(estimate, opt.radii_m);
  r.refined = summarize(refined, opt.radii_m);
  r.tracks = score_tracks(td, run, opt, w, m);
  return r;
}

}  // namespace

report evaluate(const nlohmann::json& truth, std::istream& estimates_jsonl, const options& opt) {
  const metric m = make_metric(opt, "eval options");
  const truth_data td = parse_truth(truth, opt);
  return score(td, parse_run(estimates_jsonl, opt), opt, m);
}

report evaluate(const nlohmann::json& truth, const io::run_output& run, const options& opt) {
  const metric m = make_metric(opt, "eval options");
  return score(parse_truth(truth, opt), run, opt, m);
}

std::vector<position_row> per_position(const nlohmann::json& truth, std::istream& jsonl, const options& opt) {
  const metric m = make_metric(opt, "eval options");
  const truth_data td = parse_truth(truth, opt);
  const io::run_output run = parse_run(jsonl, opt);
  const windows w = effective_windows(run, opt);
  if (td.sources.empty())
    throw input_error(diagnostic{opt.truth_name, 0, 0, "sources", "", "expected at least one source"});

  const truth_source* src = &td.sources.front();
  for (const auto& s : td.sources)
    if (s.id == 1) {
      src = &s;
      break;
    }

  const double t_begin = std::min(0.0, src->t.front());
  double t_end = std::max(src->t.back(), td.duration_s);
  if (!run.frames.empty()) t_end = std::max(t_end, run.frames.back().t_s);
  std::vector<double> bounds{t_begin};
  for (double c : src->changes)
    if (c > bounds.back() && c < t_end) bounds.push_back(c);
  bounds.push_back(t_end);

  const std::size_t num_segments = bounds.size() - 1;
  std::vector<sample_set> peaks(num_segments), estimates(num_segments);
  const std::vector<const truth_source*> only{src};
  for (const io::frame_line& f : run.frames) {
    if (!f.active || !src->active_at(f.t_s)) continue;
    auto it = std::upper_bound(bounds.begin(), bounds.end(), f.t_s);
    if (it == bounds.begin()) continue;
    std::size_t seg = static_cast<std::size_t>(it - bounds.begin()) - 1;
    if (seg >= num_segments) {
      if (f.t_s > t_end) continue;
      seg = num_segments - 1;  // t == t_end belongs to the last segment
    }
    const settle_state st = settled_out(td.all_changes, f.t_s, w);
    if (f.peak && !st.peak) {
      const match b = best_match(only, f.peak->p, f.t_s, m);
      peaks[seg].add(*f.peak, b.truth, b.err, {});
    }
    if (f.estimate && !st.estimate) {
      const match b = best_match(only, f.estimate->p, f.t_s, m);
      estimates[seg].add(*f.estimate, b.truth, b.err, {});
    }
  }

  std::vector<position_row> rows;
  for (std::size_t i = 0; i < num_segments; ++i) {
    position_row row;
    row.index = i + 1;
    row.t_start_s = bounds[i];
    row.t_end_s = bounds[i + 1];
    const vec3 p = src->position_at(0.5 * (bounds[i] + bounds[i + 1]));
    row.azimuth_deg = azimuth_deg(p);
    row.elevation_deg = elevation_deg(p);
    row.distance_m = norm(p);
    row.peak_frames = peaks[i].deg.size();
    row.estimate_frames = estimates[i].deg.size();
    if (row.peak_frames > 0) {
      row.peak_median_deg = median(peaks[i].deg);
      row.peak_median_distance_error_m = median(peaks[i].dist);
    }
    if (row.estimate_frames > 0) {
      row.estimate_median_deg = median(estimates[i].deg);
      row.estimate_median_distance_error_m = median(estimates[i].dist);
    }
    rows.push_back(row);
  }
  return rows;
}

}  // namespace earshot::eval
