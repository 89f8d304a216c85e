// SPDX-License-Identifier: MIT
// Scoring for `earshot eval` and `earshot demo`: parses the truth and the run's JSON Lines, classifies frames as
// truth-active / truth-silent, and collects direction and distance errors (docs/eval.md).
#include "earshot/eval/eval.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <utility>

#include "assignment.hpp"
#include "earshot/core/error.hpp"

namespace earshot::eval {
namespace {

using nlohmann::json;

constexpr std::size_t max_listed_problems = 20;

/// Collects diagnostics for one input and throws them together.
class problem_list {
 public:
  explicit problem_list(std::string file) : file_(std::move(file)) {}
  void add(int line, int column, std::string key_path, std::string value, std::string message) {
    ++num_;
    if (problems_.size() < max_listed_problems)
      problems_.push_back({file_, line, column, std::move(key_path), std::move(value), std::move(message)});
  }
  void throw_if_any() {
    if (num_ == 0) return;
    if (num_ > problems_.size())
      problems_.push_back({file_, 0, 0, "", "",
                           std::to_string(num_ - problems_.size()) + " more problems not listed"});
    throw input_error(std::move(problems_));
  }

 private:
  std::string file_;
  std::vector<diagnostic> problems_;
  std::size_t num_ = 0;
};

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

struct frame_line {
  int line = 0;
  double t = 0;
  bool active = false;
  std::optional<vec3> peak, estimate;
  std::vector<std::pair<long long, vec3>> tracks;  // id, position
};

struct run_data {
  std::vector<frame_line> frames;
  std::optional<double> hop_s, frame_s, average_n;
};

std::string key(const std::string& base, std::size_t i) { return base + "[" + std::to_string(i) + "]"; }

bool get_number(const json& obj, const char* name, double& out) {
  if (!obj.is_object()) return false;
  const auto it = obj.find(name);
  if (it == obj.end() || !it->is_number()) return false;
  out = it->get<double>();
  return std::isfinite(out);
}

std::string describe(const json& obj, const char* name) {
  if (!obj.is_object()) return "";
  const auto it = obj.find(name);
  if (it == obj.end()) return "";
  std::string s = it->dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

truth_data parse_truth(const json& truth, const options& opt) {
  problem_list problems(opt.truth_name);
  truth_data out;
  if (!truth.is_object()) {
    problems.add(0, 0, "", "", "expected a JSON object with \"sources\"");
    problems.throw_if_any();
  }
  double duration = 0;
  if (get_number(truth, "duration", duration)) out.duration_s = duration;
  const auto srcs = truth.find("sources");
  if (srcs == truth.end() || !srcs->is_array()) {
    problems.add(0, 0, "sources", describe(truth, "sources"),
                 srcs == truth.end() ? "missing; expected an array of sources" : "expected an array of sources");
    problems.throw_if_any();
  }
  for (std::size_t si = 0; si < srcs->size(); ++si) {
    const json& js = (*srcs)[si];
    const std::string base = key("sources", si);
    truth_source src;
    src.id = static_cast<int>(si + 1);
    if (!js.is_object()) {
      problems.add(0, 0, base, "", "expected an object with \"positions\", \"changes\" and \"active\"");
      continue;
    }
    if (const auto id = js.find("id"); id != js.end()) {
      if (id->is_number_integer())
        src.id = id->get<int>();
      else
        problems.add(0, 0, base + ".id", id->dump(), "expected an integer");
    }
    // positions
    const auto pos = js.find("positions");
    if (pos == js.end() || !pos->is_array() || pos->empty()) {
      problems.add(0, 0, base + ".positions", describe(js, "positions"),
                   pos == js.end() ? "missing; expected a non-empty array of {t, x, y, z}"
                                   : "expected a non-empty array of {t, x, y, z}");
    } else {
      for (std::size_t pi = 0; pi < pos->size(); ++pi) {
        const json& jp = (*pos)[pi];
        const std::string pk = key(base + ".positions", pi);
        double t = 0;
        vec3 p;
        bool ok = true;
        for (const char* name : {"t", "x", "y", "z"}) {
          double v = 0;
          if (!get_number(jp, name, v)) {
            problems.add(0, 0, pk + "." + name, describe(jp, name),
                         std::string(jp.is_object() && jp.contains(name) ? "" : "missing; ") +
                             "expected a number");
            ok = false;
            continue;
          }
          if (name[0] == 't') t = v;
          if (name[0] == 'x') p.x = v;
          if (name[0] == 'y') p.y = v;
          if (name[0] == 'z') p.z = v;
        }
        if (!ok) continue;
        if (!src.t.empty() && t < src.t.back()) {
          problems.add(0, 0, pk + ".t", std::to_string(t), "expected times in increasing order");
          continue;
        }
        src.t.push_back(t);
        src.p.push_back(p);
      }
    }
    // changes
    const auto ch = js.find("changes");
    if (ch == js.end() || !ch->is_array()) {
      problems.add(0, 0, base + ".changes", describe(js, "changes"),
                   ch == js.end() ? "missing; expected an array of times (s), possibly empty"
                                  : "expected an array of times (s), possibly empty");
    } else {
      for (std::size_t ci = 0; ci < ch->size(); ++ci) {
        const json& jc = (*ch)[ci];
        if (!jc.is_number() || !std::isfinite(jc.get<double>())) {
          problems.add(0, 0, key(base + ".changes", ci), jc.dump(), "expected a number (s)");
          continue;
        }
        src.changes.push_back(jc.get<double>());
      }
      std::sort(src.changes.begin(), src.changes.end());
    }
    // active intervals
    const auto act = js.find("active");
    if (act == js.end() || !act->is_array()) {
      problems.add(0, 0, base + ".active", describe(js, "active"),
                   act == js.end() ? "missing; expected an array of [start, end] intervals (s)"
                                   : "expected an array of [start, end] intervals (s)");
    } else {
      for (std::size_t ai = 0; ai < act->size(); ++ai) {
        const json& ja = (*act)[ai];
        if (!ja.is_array() || ja.size() != 2 || !ja[0].is_number() || !ja[1].is_number() ||
            ja[0].get<double>() > ja[1].get<double>()) {
          problems.add(0, 0, key(base + ".active", ai), ja.dump(), "expected [start, end] with start <= end (s)");
          continue;
        }
        src.active.emplace_back(ja[0].get<double>(), ja[1].get<double>());
      }
    }
    out.sources.push_back(std::move(src));
  }
  problems.throw_if_any();
  for (const auto& s : out.sources) {
    out.all_changes.insert(out.all_changes.end(), s.changes.begin(), s.changes.end());
    for (const auto& iv : s.active) {
      out.edges.push_back(iv.first);
      out.edges.push_back(iv.second);
    }
  }
  std::sort(out.all_changes.begin(), out.all_changes.end());
  std::sort(out.edges.begin(), out.edges.end());
  return out;
}

/// A position from a frame line: x, y, z, or else azimuth, elevation (degrees) and distance (m, default 1).
bool parse_point(const json& j, vec3& out) {
  if (get_number(j, "x", out.x) && get_number(j, "y", out.y) && get_number(j, "z", out.z)) return true;
  double az = 0, el = 0, d = 1;
  if (get_number(j, "azimuth", az) && get_number(j, "elevation", el)) {
    if (j.contains("distance") && !get_number(j, "distance", d)) return false;
    out = from_spherical_deg(az, el, d);
    return true;
  }
  return false;
}

std::string snippet(const std::string& s) {
  return s.size() > 40 ? s.substr(0, 37) + "..." : s;
}

/// The part of a nlohmann parse error after its own "line L, column C: " prefix (the line there is always 1).
std::string parse_reason(const std::string& what) {
  const auto col = what.find("column ");
  if (col != std::string::npos) {
    const auto colon = what.find(": ", col);
    if (colon != std::string::npos) return what.substr(colon + 2);
  }
  return what;
}

run_data parse_run(std::istream& in, const options& opt) {
  problem_list problems(opt.estimates_name);
  run_data run;
  std::string text;
  int line_no = 0;
  while (std::getline(in, text)) {
    ++line_no;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    if (text.find_first_not_of(" \t") == std::string::npos) continue;
    json j;
    try {
      j = json::parse(text);
    } catch (const json::parse_error& e) {
      problems.add(line_no, static_cast<int>(e.byte), "", snippet(text),
                   "not valid JSON (" + parse_reason(e.what()) + "); expected one JSON object per line");
      continue;
    }
    if (!j.is_object() || !j.contains("type") || !j["type"].is_string()) {
      problems.add(line_no, 0, "", snippet(text), "expected a JSON object with a string \"type\"");
      continue;
    }
    const std::string type = j["type"].get<std::string>();
    if (type == "end") {
      auto field = [&](const char* name, std::optional<double>& out, bool zero_ok) {
        const auto it = j.find(name);
        if (it == j.end() || it->is_null()) return;
        if (!it->is_number() || !(it->get<double>() > 0 || (zero_ok && it->get<double>() == 0))) {
          problems.add(line_no, 0, name, it->dump(), zero_ok ? "expected a number >= 0" : "expected a positive number");
          return;
        }
        out = it->get<double>();
      };
      field("hop_s", run.hop_s, false);
      field("frame_s", run.frame_s, false);
      field("average_n", run.average_n, true);
      continue;
    }
    if (type != "frame") continue;
    frame_line f;
    f.line = line_no;
    bool ok = true;
    if (!get_number(j, "t", f.t)) {
      problems.add(line_no, 0, "t", describe(j, "t"), "expected \"t\": the frame centre in seconds (number)");
      ok = false;
    }
    const auto act = j.find("active");
    if (act == j.end() || !act->is_boolean()) {
      problems.add(line_no, 0, "active", describe(j, "active"), "expected \"active\": true or false");
      ok = false;
    } else {
      f.active = act->get<bool>();
    }
    for (const char* name : {"peak", "estimate"}) {
      const auto it = j.find(name);
      if (it == j.end() || it->is_null()) continue;
      vec3 p;
      if (!parse_point(*it, p)) {
        problems.add(line_no, 0, name, snippet(it->dump()),
                     "expected null or an object with numbers x, y, z (or azimuth, elevation, distance)");
        ok = false;
        continue;
      }
      (name[0] == 'p' ? f.peak : f.estimate) = p;
    }
    if (const auto tr = j.find("tracks"); tr != j.end() && !tr->is_null()) {
      if (!tr->is_array()) {
        problems.add(line_no, 0, "tracks", snippet(tr->dump()), "expected an array of tracks");
        ok = false;
      } else {
        for (std::size_t i = 0; i < tr->size(); ++i) {
          const json& jt = (*tr)[i];
          vec3 p;
          const auto id = jt.is_object() ? jt.find("id") : jt.end();
          if (!jt.is_object() || id == jt.end() || !id->is_number_integer() || !parse_point(jt, p)) {
            problems.add(line_no, 0, key("tracks", i), snippet(jt.dump()),
                         "expected an object with an integer id and numbers x, y, z (or azimuth, elevation)");
            ok = false;
            continue;
          }
          f.tracks.emplace_back(id->get<long long>(), p);
        }
      }
    }
    if (ok) run.frames.push_back(f);
  }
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
    case metric_kind::azimuth: return "azimuth";
    case metric_kind::axis: return "axis";
    case metric_kind::angle: break;
  }
  return "angle";
}

struct windows {
  double peak_s = 0.1;            // window length centred on t
  double estimate_settle_s = 1.0;  // after a change
};

windows effective_windows(const run_data& run, const options& opt) {
  windows w;
  if (opt.peak_settle_s >= 0)
    w.peak_s = opt.peak_settle_s;
  else if (run.frame_s)
    w.peak_s = *run.frame_s;
  if (opt.estimate_settle_s >= 0)
    w.estimate_settle_s = opt.estimate_settle_s;
  else if (run.average_n && run.hop_s)
    w.estimate_settle_s = *run.average_n * *run.hop_s + (run.frame_s ? *run.frame_s / 2 : 0.0);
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

struct sample_set {
  std::vector<double> deg, dist;
  std::size_t sphere_hits = 0, settle_skipped = 0;

  void add(vec3 est, vec3 truth, double err_deg, const std::vector<double>& radii) {
    deg.push_back(err_deg);
    const double de = norm(est), dt = norm(truth);
    dist.push_back(std::abs(de - dt));
    if (!radii.empty() && nearest_radius(radii, de) == nearest_radius(radii, dt)) ++sphere_hits;
  }
};

/// Quantile q in [0, 1] with linear interpolation between order statistics (sorted input).
double quantile_sorted(const std::vector<double>& v, double q) {
  if (v.empty()) return 0;
  const double h = q * static_cast<double>(v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(h));
  if (lo + 1 >= v.size()) return v.back();
  return v[lo] + (h - static_cast<double>(lo)) * (v[lo + 1] - v[lo]);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return quantile_sorted(v, 0.5);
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
track_report score_tracks(const truth_data& td, const run_data& run, const options& opt, const windows& w,
                          const metric& m) {
  track_report out;
  out.ospa_cutoff_deg = opt.ospa_cutoff_deg;
  out.ospa_order = opt.ospa_order;
  const std::size_t num_sources = td.sources.size();
  std::vector<std::vector<double>> errors(num_sources);
  std::vector<std::optional<long long>> last_id(num_sources);
  out.sources.resize(num_sources);
  for (std::size_t s = 0; s < num_sources; ++s) out.sources[s].id = td.sources[s].id;
  std::set<long long> all_ids, assigned_ids, silent_ids;
  std::size_t silent_frames = 0;
  double ospa_sum = 0;
  std::vector<std::size_t> active;
  std::vector<vec3> truth_at;
  std::vector<std::vector<double>> cost, dist;
  for (const frame_line& f : run.frames) {
    for (const auto& [id, p] : f.tracks) all_ids.insert(id);
    if (!f.tracks.empty()) ++out.frames_with_tracks;
    active.clear();
    truth_at.clear();
    for (std::size_t s = 0; s < num_sources; ++s)
      if (td.sources[s].active_at(f.t)) {
        active.push_back(s);
        truth_at.push_back(td.sources[s].position_at(f.t));
      }
    if (active.empty() && !any_in_open(td.edges, f.t - opt.silence_margin_s, f.t + opt.silence_margin_s)) {
      ++silent_frames;
      for (const auto& [id, p] : f.tracks) silent_ids.insert(id);
    }
    // Errors between the active sources (rows) and the tracks (columns).
    const std::size_t nt = f.tracks.size();
    dist.assign(active.size(), std::vector<double>(nt, 0.0));
    cost.assign(active.size(), std::vector<double>(nt, std::numeric_limits<double>::infinity()));
    for (std::size_t a = 0; a < active.size(); ++a)
      for (std::size_t k = 0; k < nt; ++k) {
        dist[a][k] = m(f.tracks[k].second, truth_at[a]);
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
        if (!taken[k] && f.tracks[k].first == *last && std::isfinite(cost[a][k])) {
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
      const bool settling = any_in(td.sources[s].changes, f.t - w.peak_s / 2, f.t + w.peak_s / 2) ||
                            any_in_open(td.sources[s].changes, f.t - opt.track_settle_s, f.t);
      if (!settling) ++sc.active_frames;
      if (assign[a] < 0) continue;
      const long long id = f.tracks[static_cast<std::size_t>(assign[a])].first;
      assigned_ids.insert(id);
      if (std::find(sc.track_ids.begin(), sc.track_ids.end(), id) == sc.track_ids.end()) sc.track_ids.push_back(id);
      if (last_id[s] && *last_id[s] != id) ++sc.id_switches;
      last_id[s] = id;
      if (settling) continue;
      ++sc.tracked_frames;
      errors[s].push_back(dist[a][static_cast<std::size_t>(assign[a])]);
    }
  }
  for (std::size_t s = 0; s < num_sources; ++s) {
    track_source_score& sc = out.sources[s];
    if (sc.active_frames > 0)
      sc.detection_rate = static_cast<double>(sc.tracked_frames) / static_cast<double>(sc.active_frames);
    std::sort(errors[s].begin(), errors[s].end());
    sc.median_deg = quantile_sorted(errors[s], 0.5);
    sc.p90_deg = quantile_sorted(errors[s], 0.9);
  }
  out.distinct_tracks = all_ids.size();
  for (long long id : all_ids)
    if (assigned_ids.count(id) == 0) ++out.unassigned_tracks;
  for (long long id : silent_ids)
    if (assigned_ids.count(id) == 0) ++out.false_tracks;
  // The hop: from the end line, else the median spacing of the frames.
  double hop = run.hop_s.value_or(0.0);
  if (hop <= 0 && run.frames.size() > 1) {
    std::vector<double> d;
    for (std::size_t i = 1; i < run.frames.size(); ++i) d.push_back(run.frames[i].t - run.frames[i - 1].t);
    hop = median(d);
  }
  out.silent_minutes = static_cast<double>(silent_frames) * std::max(hop, 0.0) / 60.0;
  if (out.silent_minutes > 0) out.false_tracks_per_minute = static_cast<double>(out.false_tracks) / out.silent_minutes;
  if (out.ospa_frames > 0) out.ospa_deg = ospa_sum / static_cast<double>(out.ospa_frames);
  return out;
}

}  // namespace

report evaluate(const nlohmann::json& truth, std::istream& estimates_jsonl, const options& opt) {
  const metric m = make_metric(opt, "eval options");
  const truth_data td = parse_truth(truth, opt);
  const run_data run = parse_run(estimates_jsonl, opt);
  const windows w = effective_windows(run, opt);

  report r;
  r.mode = metric_name(m);
  r.peak_settle_s = w.peak_s;
  r.estimate_settle_s = w.estimate_settle_s;
  r.frames = run.frames.size();
  std::size_t detected = 0, false_active = 0;
  sample_set peak, estimate;
  std::vector<const truth_source*> active;
  for (const frame_line& f : run.frames) {
    active.clear();
    for (const auto& s : td.sources)
      if (s.active_at(f.t)) active.push_back(&s);
    if (active.empty()) {
      if (!any_in_open(td.edges, f.t - opt.silence_margin_s, f.t + opt.silence_margin_s)) {
        ++r.truth_silent_frames;
        if (f.active) ++false_active;
      }
      continue;
    }
    ++r.truth_active_frames;
    if (!f.active) continue;
    ++detected;
    const settle_state st = settled_out(td.all_changes, f.t, w);
    if (f.peak) {
      if (st.peak) {
        ++peak.settle_skipped;
      } else {
        const match b = best_match(active, *f.peak, f.t, m);
        peak.add(*f.peak, b.truth, b.err, opt.radii_m);
      }
    }
    if (f.estimate) {
      if (st.estimate) {
        ++estimate.settle_skipped;
      } else {
        const match b = best_match(active, *f.estimate, f.t, m);
        estimate.add(*f.estimate, b.truth, b.err, opt.radii_m);
      }
    }
  }
  if (r.truth_active_frames > 0)
    r.detection_rate = static_cast<double>(detected) / static_cast<double>(r.truth_active_frames);
  if (r.truth_silent_frames > 0)
    r.false_activity = static_cast<double>(false_active) / static_cast<double>(r.truth_silent_frames);
  r.peak = summarize(peak, opt.radii_m);
  r.estimate = summarize(estimate, opt.radii_m);
  r.tracks = score_tracks(td, run, opt, w, m);
  return r;
}

std::vector<position_row> per_position(const nlohmann::json& truth, std::istream& jsonl, const options& opt) {
  const metric m = make_metric(opt, "eval options");
  const truth_data td = parse_truth(truth, opt);
  const run_data run = parse_run(jsonl, opt);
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
  if (!run.frames.empty()) t_end = std::max(t_end, run.frames.back().t);
  std::vector<double> bounds{t_begin};
  for (double c : src->changes)
    if (c > bounds.back() && c < t_end) bounds.push_back(c);
  bounds.push_back(t_end);

  const std::size_t num_segments = bounds.size() - 1;
  std::vector<sample_set> peaks(num_segments), estimates(num_segments);
  const std::vector<const truth_source*> only{src};
  for (const frame_line& f : run.frames) {
    if (!f.active || !src->active_at(f.t)) continue;
    auto it = std::upper_bound(bounds.begin(), bounds.end(), f.t);
    if (it == bounds.begin()) continue;
    std::size_t seg = static_cast<std::size_t>(it - bounds.begin()) - 1;
    if (seg >= num_segments) {
      if (f.t > t_end) continue;
      seg = num_segments - 1;  // t == t_end belongs to the last segment
    }
    const settle_state st = settled_out(td.all_changes, f.t, w);
    if (f.peak && !st.peak) {
      const match b = best_match(only, *f.peak, f.t, m);
      peaks[seg].add(*f.peak, b.truth, b.err, {});
    }
    if (f.estimate && !st.estimate) {
      const match b = best_match(only, *f.estimate, f.t, m);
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
