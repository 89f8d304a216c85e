// SPDX-License-Identifier: MIT
// Scoring of fused positions in metres against a world truth (eval/fused.hpp, docs/eval.md "Fused positions").
#include "earshot/eval/fused.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <string>

#include "assignment.hpp"
#include "earshot/io/run_reader.hpp"
#include "text.hpp"
#include "truth_data.hpp"

namespace earshot::eval {

namespace {

using nlohmann::json;

/// After a jump of a truth source's position, its frames within this time are not scored.
constexpr double settle_after_change_s = 0.5;

struct fused_point {
  long long id = 0;
  vec3 p;
  double sigma_m = 0;
};
struct fused_line {
  int line = 0;
  double t_s = 0;
  std::vector<fused_point> sources;
};

bool number_field(const json& j, const char* key, double& out) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return false;
  out = it->get<double>();
  return std::isfinite(out);
}

std::vector<fused_line> read_fused(std::istream& in, io::problem_list& problems) {
  std::vector<fused_line> out;
  std::string text;
  int line = 0;
  while (std::getline(in, text)) {
    ++line;
    if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto j = io::parse_json(text, line, "expected one JSON object per line", problems);
    if (!j) continue;
    if (!j->is_object() || !j->contains("type") || (*j)["type"] != "fused") continue;  // stats, end: not scored
    fused_line f;
    f.line = line;
    if (!number_field(*j, "t", f.t_s)) {
      problems.add(line, "t", j->contains("t") ? &(*j)["t"] : nullptr, "expected a number (s)");
      continue;
    }
    const auto sources = j->find("sources");
    if (sources == j->end() || !sources->is_array()) {
      problems.add(line, "sources", sources == j->end() ? nullptr : &*sources, "expected an array of sources");
      continue;
    }
    bool ok = true;
    for (std::size_t k = 0; k < sources->size() && ok; ++k) {
      const json& s = (*sources)[k];
      const std::string path = "sources[" + std::to_string(k) + "]";
      fused_point p;
      if (!s.is_object() || !s.contains("id") || !s["id"].is_number_integer()) {
        problems.add(line, path + ".id", s.is_object() && s.contains("id") ? &s["id"] : nullptr,
                     "expected an integer id");
        ok = false;
        break;
      }
      p.id = s["id"].get<long long>();
      for (const char* key : {"x", "y", "z"}) {
        double v = 0;
        if (!number_field(s, key, v)) {
          problems.add(line, path + "." + key, s.contains(key) ? &s[key] : nullptr, "expected a number (m, world)");
          ok = false;
          break;
        }
        (key[0] == 'x' ? p.p.x : key[0] == 'y' ? p.p.y : p.p.z) = v;
      }
      number_field(s, "sigma_m", p.sigma_m);
      f.sources.push_back(p);
    }
    if (ok) out.push_back(std::move(f));
  }
  return out;
}

}  // namespace

bool has_fused_lines(std::istream& in) {
  std::string text;
  while (std::getline(in, text)) {
    const json j = json::parse(text, nullptr, false);
    if (!j.is_discarded() && j.is_object() && j.contains("type") && j["type"] == "fused") return true;
  }
  return false;
}

fused_report evaluate_fused(const json& truth, std::istream& in, const fused_options& opt) {
  io::problem_list problems(opt.truth_name);
  if (!truth.is_object() || !truth.contains("frame") || truth["frame"] != "world")
    problems.add(0, "frame", truth.is_object() && truth.contains("frame") ? &truth["frame"] : nullptr,
                 "fused positions are in world coordinates; expected the world truth of a several-array scene "
                 "(\"frame\": \"world\", written by earshot simulate for a scene with array_N blocks)");
  problems.throw_if_any();
  const detail::truth_data td = detail::to_truth_data(io::read_truth(truth, problems));
  problems.throw_if_any();
  io::problem_list line_problems(opt.estimates_name);
  const std::vector<fused_line> lines = read_fused(in, line_problems);
  line_problems.throw_if_any();

  fused_report r;
  r.gate_m = opt.gate_m;
  r.frames = lines.size();
  const std::size_t ns = td.sources.size();
  r.sources.resize(ns);
  std::vector<std::vector<double>> errors(ns);
  std::vector<double> all_errors, sigmas;
  std::vector<long long> last_id(ns, -1);
  for (std::size_t s = 0; s < ns; ++s) r.sources[s].id = td.sources[s].id;
  for (const auto& f : lines) {
    std::vector<std::size_t> active;
    for (std::size_t s = 0; s < ns; ++s) {
      const auto& src = td.sources[s];
      if (!src.active_at(f.t_s)) continue;
      const auto c = std::upper_bound(src.changes.begin(), src.changes.end(), f.t_s - settle_after_change_s);
      if (c != src.changes.end() && *c <= f.t_s) continue;
      active.push_back(s);
    }
    std::vector<std::vector<double>> cost(active.size(), std::vector<double>(f.sources.size()));
    for (std::size_t a = 0; a < active.size(); ++a)
      for (std::size_t k = 0; k < f.sources.size(); ++k) {
        const double d = norm(f.sources[k].p - td.sources[active[a]].position_at(f.t_s));
        cost[a][k] = d <= opt.gate_m ? d : std::numeric_limits<double>::infinity();
      }
    const std::vector<int> pick = detail::best_assignment(cost, f.sources.size(), opt.gate_m);
    std::vector<char> taken(f.sources.size(), 0);
    for (std::size_t a = 0; a < active.size(); ++a) {
      auto& sc = r.sources[active[a]];
      ++sc.active_frames;
      if (pick[a] < 0) continue;
      const auto& fp = f.sources[static_cast<std::size_t>(pick[a])];
      taken[static_cast<std::size_t>(pick[a])] = 1;
      ++sc.detected_frames;
      errors[active[a]].push_back(cost[a][static_cast<std::size_t>(pick[a])]);
      all_errors.push_back(cost[a][static_cast<std::size_t>(pick[a])]);
      sigmas.push_back(fp.sigma_m);
      if (last_id[active[a]] >= 0 && last_id[active[a]] != fp.id) ++sc.id_switches;
      last_id[active[a]] = fp.id;
      if (std::find(sc.fused_ids.begin(), sc.fused_ids.end(), fp.id) == sc.fused_ids.end())
        sc.fused_ids.push_back(fp.id);
    }
    for (char t : taken) r.unassigned += t ? 0 : 1;
  }
  for (std::size_t s = 0; s < ns; ++s) {
    auto& sc = r.sources[s];
    std::sort(errors[s].begin(), errors[s].end());
    sc.median_m = detail::quantile_sorted(errors[s], 0.5);
    sc.p90_m = detail::quantile_sorted(errors[s], 0.9);
    sc.detection_share = sc.active_frames > 0 ? static_cast<double>(sc.detected_frames) / sc.active_frames : 0.0;
    r.active_source_frames += sc.active_frames;
    r.detected_source_frames += sc.detected_frames;
    r.id_switches += sc.id_switches;
  }
  std::sort(all_errors.begin(), all_errors.end());
  std::sort(sigmas.begin(), sigmas.end());
  r.median_m = detail::quantile_sorted(all_errors, 0.5);
  r.p90_m = detail::quantile_sorted(all_errors, 0.9);
  r.median_sigma_m = detail::quantile_sorted(sigmas, 0.5);
  r.detection_share =
      r.active_source_frames > 0 ? static_cast<double>(r.detected_source_frames) / r.active_source_frames : 0.0;
  return r;
}

nlohmann::json fused_report::to_json() const {
  const bool scored = detected_source_frames > 0;
  auto or_null = [](bool ok, double v) { return ok ? json(v) : json(nullptr); };
  json list = json::array();
  for (const auto& s : sources)
    list.push_back({{"id", s.id},
                    {"active_frames", s.active_frames},
                    {"detected_frames", s.detected_frames},
                    {"detection_share", or_null(s.active_frames > 0, s.detection_share)},
                    {"median_m", or_null(s.detected_frames > 0, s.median_m)},
                    {"p90_m", or_null(s.detected_frames > 0, s.p90_m)},
                    {"id_switches", s.id_switches},
                    {"fused_ids", s.fused_ids}});
  return {{"mode", "fused"},
          {"frames", frames},
          {"gate_m", gate_m},
          {"active_source_frames", active_source_frames},
          {"detected_source_frames", detected_source_frames},
          {"detection_share", or_null(active_source_frames > 0, detection_share)},
          {"median_m", or_null(scored, median_m)},
          {"p90_m", or_null(scored, p90_m)},
          {"median_sigma_m", or_null(scored, median_sigma_m)},
          {"unassigned_source_frames", unassigned},
          {"id_switches", id_switches},
          {"sources", std::move(list)}};
}

std::string fused_report::to_table() const {
  using text::fmt;
  using text::pad_left;
  std::ostringstream o;
  o << "Fused positions (world, m): " << frames << " fused frames, gate " << fmt("%.2f", gate_m) << " m\n";
  o << "source  active  detected  share  median_m  p90_m  id_switches  fused ids\n";
  for (const auto& s : sources) {
    std::string ids;
    for (auto id : s.fused_ids) ids += (ids.empty() ? "" : ",") + std::to_string(id);
    o << pad_left(std::to_string(s.id), 6) << pad_left(std::to_string(s.active_frames), 8)
      << pad_left(std::to_string(s.detected_frames), 10) << pad_left(fmt("%.3f", s.detection_share), 7)
      << pad_left(s.detected_frames ? fmt("%.3f", s.median_m) : "-", 10)
      << pad_left(s.detected_frames ? fmt("%.3f", s.p90_m) : "-", 7) << pad_left(std::to_string(s.id_switches), 13)
      << "  " << ids << "\n";
  }
  o << "all   " << pad_left(std::to_string(active_source_frames), 8)
    << pad_left(std::to_string(detected_source_frames), 10) << pad_left(fmt("%.3f", detection_share), 7)
    << pad_left(detected_source_frames ? fmt("%.3f", median_m) : "-", 10)
    << pad_left(detected_source_frames ? fmt("%.3f", p90_m) : "-", 7) << pad_left(std::to_string(id_switches), 13)
    << "\n";
  o << "median sigma_m of the assigned sources: " << (detected_source_frames ? fmt("%.3f", median_sigma_m) : "-")
    << "; fused source-frames assigned to no truth source: " << unassigned << "\n";
  return o.str();
}

}  // namespace earshot::eval
