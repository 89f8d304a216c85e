// SPDX-License-Identifier: MIT
// Presentation of eval results: JSON (snake_case, null for statistics of empty sets, never NaN) and plain-text
// tables for a person.
#include <cmath>
#include <cstdio>
#include <string>

#include "earshot/eval/eval.hpp"
#include "text.hpp"

namespace earshot::eval {
namespace {

using nlohmann::json;

json number_or_null(double v, bool valid = true) { return valid && std::isfinite(v) ? json(v) : json(nullptr); }

json number_or_null(const std::optional<double>& v) { return v ? number_or_null(*v) : json(nullptr); }

json coverage_json(const distance_coverage& c) {
  const bool any = c.count > 0;
  return json{{"count", c.count},
              {"median_sigma_m", number_or_null(c.median_sigma_m, any)},
              {"within_1_sigma", number_or_null(c.within_1_sigma, any)},
              {"within_2_sigma", number_or_null(c.within_2_sigma, any)}};
}

json summary_json(const error_summary& s) {
  const bool any = s.count > 0;
  return json{{"count", s.count},
              {"settle_skipped", s.settle_skipped},
              {"median_deg", number_or_null(s.median_deg, any)},
              {"p90_deg", number_or_null(s.p90_deg, any)},
              {"within_10_deg", number_or_null(s.within_10_deg, any)},
              {"median_distance_error_m", number_or_null(s.median_distance_error_m, any)},
              {"right_sphere", number_or_null(s.right_sphere, any && s.right_sphere >= 0)},
              {"distance_sigma", coverage_json(s.distance)}};
}

using text::fmt;
using text::pad_left;
using text::pad_right;

std::string cell(const std::optional<double>& v, const char* format) { return v ? fmt(format, *v) : "-"; }

std::string summary_row(const char* name, const error_summary& s) {
  const bool any = s.count > 0;
  auto opt = [any](double v) { return any ? std::optional<double>(v) : std::nullopt; };
  std::string row = pad_right(name, 10);
  row += pad_left(std::to_string(s.count), 8);
  row += pad_left(cell(opt(s.median_deg), "%.2f"), 12);
  row += pad_left(cell(opt(s.p90_deg), "%.2f"), 10);
  row += pad_left(cell(opt(100.0 * s.within_10_deg), "%.1f"), 12);
  row += pad_left(cell(opt(s.median_distance_error_m), "%.3f"), 20);
  row += pad_left(cell(s.right_sphere >= 0 ? opt(100.0 * s.right_sphere) : std::nullopt, "%.1f"), 16);
  return row + "\n";
}

std::string rate_line(const char* name, double rate, std::size_t total, const char* what) {
  std::string s = std::string(name) + ": ";
  if (total == 0) return s + "- (no " + what + " frames)\n";
  const auto hits = static_cast<long long>(std::llround(rate * static_cast<double>(total)));
  return s + fmt("%.1f", 100.0 * rate) + " % (" + std::to_string(hits) + " of " + std::to_string(total) + " " + what +
         " frames)\n";
}

json tracks_json(const track_report& t) {
  json sources = json::array();
  for (const auto& s : t.sources) {
    const bool any = s.tracked_frames > 0;
    sources.push_back(json{{"id", s.id},
                           {"active_frames", s.active_frames},
                           {"tracked_frames", s.tracked_frames},
                           {"detection_rate", number_or_null(s.detection_rate, s.active_frames > 0)},
                           {"median_deg", number_or_null(s.median_deg, any)},
                           {"p90_deg", number_or_null(s.p90_deg, any)},
                           {"median_distance_error_m", number_or_null(s.median_distance_error_m, any)},
                           {"distance_sigma", coverage_json(s.distance)},
                           {"id_switches", s.id_switches},
                           {"track_ids", s.track_ids}});
  }
  return json{{"sources", std::move(sources)},
              {"frames_with_tracks", t.frames_with_tracks},
              {"distinct_tracks", t.distinct_tracks},
              {"unassigned_tracks", t.unassigned_tracks},
              {"false_tracks", t.false_tracks},
              {"silent_minutes", number_or_null(t.silent_minutes)},
              {"false_tracks_per_minute", number_or_null(t.false_tracks_per_minute, t.silent_minutes > 0)},
              {"ospa_deg", number_or_null(t.ospa_deg, t.ospa_frames > 0)},
              {"ospa_frames", t.ospa_frames},
              {"ospa_cutoff_deg", number_or_null(t.ospa_cutoff_deg)},
              {"ospa_order", number_or_null(t.ospa_order)}};
}

std::string tracks_table(const track_report& t) {
  std::string s = "tracks: " + std::to_string(t.distinct_tracks) + " ids, " + std::to_string(t.unassigned_tracks) +
                  " never assigned to a source; " + std::to_string(t.frames_with_tracks) + " frames with tracks\n";
  s += pad_right("source", 10) + pad_left("active", 8) + pad_left("tracked %", 11) + pad_left("median deg", 12) +
       pad_left("p90 deg", 10) + pad_left("id switches", 13) + "  track ids\n";
  for (const auto& src : t.sources) {
    const bool any = src.tracked_frames > 0;
    std::string ids;
    for (long long id : src.track_ids) ids += (ids.empty() ? "" : ",") + std::to_string(id);
    s += pad_right(std::to_string(src.id), 10) + pad_left(std::to_string(src.active_frames), 8);
    s += pad_left(
        cell(src.active_frames > 0 ? std::optional<double>(100.0 * src.detection_rate) : std::nullopt, "%.1f"), 11);
    s += pad_left(cell(any ? std::optional<double>(src.median_deg) : std::nullopt, "%.2f"), 12);
    s += pad_left(cell(any ? std::optional<double>(src.p90_deg) : std::nullopt, "%.2f"), 10);
    s += pad_left(std::to_string(src.id_switches), 13) + "  " + (ids.empty() ? "-" : ids) + "\n";
  }
  s += "false tracks: " + std::to_string(t.false_tracks) + " in " + fmt("%.2f", t.silent_minutes) +
       " min of truth silence";
  s += t.silent_minutes > 0 ? " (" + fmt("%.2f", t.false_tracks_per_minute) + " per min)\n" : "\n";
  s += "OSPA (cutoff " + fmt("%g", t.ospa_cutoff_deg) + " deg, order " + fmt("%g", t.ospa_order) + "): " +
       (t.ospa_frames > 0 ? fmt("%.2f", t.ospa_deg) + " deg mean over " + std::to_string(t.ospa_frames) + " frames\n"
                          : std::string("-\n"));
  return s;
}

const char* mode_text(const std::string& mode) {
  if (mode == "azimuth") return "|azimuth difference| (azimuth only), degrees";
  if (mode == "axis") return "|difference of angles to the line axis|, degrees";
  return "angle between estimated and true directions, degrees";
}

}  // namespace

nlohmann::json report::to_json() const {
  return json{{"frames", frames},
              {"truth_active_frames", truth_active_frames},
              {"truth_silent_frames", truth_silent_frames},
              {"detection_rate", number_or_null(detection_rate, truth_active_frames > 0)},
              {"false_activity", number_or_null(false_activity, truth_silent_frames > 0)},
              {"mode", mode},
              {"peak_settle_s", number_or_null(peak_settle_s)},
              {"estimate_settle_s", number_or_null(estimate_settle_s)},
              {"peak", summary_json(peak)},
              {"estimate", summary_json(estimate)},
              {"refined", summary_json(refined)},
              {"tracks", tracks_json(tracks)}};
}

std::string report::to_table() const {
  std::string s = "direction error: ";
  s += mode_text(mode);
  s += "\n";
  s += pad_right("", 10) + pad_left("frames", 8) + pad_left("median deg", 12) + pad_left("p90 deg", 10) +
       pad_left("<=10 deg %", 12) + pad_left("median dist err m", 20) + pad_left("right sphere %", 16) + "\n";
  s += summary_row("peak", peak);
  s += summary_row("estimate", estimate);
  s += summary_row("refined", refined);
  for (const auto& [name, c] :
       {std::pair<const char*, const distance_coverage&>{"estimate", estimate.distance}, {"refined", refined.distance}})
    if (c.count > 0)
      s += std::string("distance sigma, ") + name + ": median " + fmt("%.3f", c.median_sigma_m) +
           " m; error within 1 / 2 sigma in " + fmt("%.1f", 100.0 * c.within_1_sigma) + " / " +
           fmt("%.1f", 100.0 * c.within_2_sigma) + " % of " + std::to_string(c.count) + " frames\n";
  s += rate_line("detection rate", detection_rate, truth_active_frames, "truth-active");
  s += rate_line("false activity", false_activity, truth_silent_frames, "truth-silent");
  s += "frames: " + std::to_string(frames) +
       "; not scored near a change of position: " + std::to_string(peak.settle_skipped) + " peak (window " +
       fmt("%.3f", peak_settle_s) + " s), " + std::to_string(estimate.settle_skipped) + " estimate (settle " +
       fmt("%.3f", estimate_settle_s) + " s)\n";
  s += tracks_table(tracks);
  return s;
}

std::string per_position_table(const std::vector<position_row>& rows) {
  std::string s = pad_left("#", 3) + pad_left("from s", 8) + pad_left("to s", 8) + pad_left("azimuth", 9) +
                  pad_left("elev", 7) + pad_left("dist m", 8) + pad_left("est n", 7) + pad_left("est deg", 9) +
                  pad_left("peak n", 8) + pad_left("peak deg", 10) + pad_left("est dist err m", 16) + "\n";
  for (const auto& r : rows) {
    s += pad_left(std::to_string(r.index), 3);
    s += pad_left(fmt("%.2f", r.t_start_s), 8);
    s += pad_left(fmt("%.2f", r.t_end_s), 8);
    s += pad_left(fmt("%.1f", r.azimuth_deg), 9);
    s += pad_left(fmt("%.1f", r.elevation_deg), 7);
    s += pad_left(fmt("%.2f", r.distance_m), 8);
    s += pad_left(std::to_string(r.estimate_frames), 7);
    s += pad_left(cell(r.estimate_median_deg, "%.1f"), 9);
    s += pad_left(std::to_string(r.peak_frames), 8);
    s += pad_left(cell(r.peak_median_deg, "%.1f"), 10);
    s += pad_left(cell(r.estimate_median_distance_error_m, "%.2f"), 16);
    s += "\n";
  }
  return s;
}

nlohmann::json per_position_json(const std::vector<position_row>& rows) {
  json out = json::array();
  for (const auto& r : rows) {
    out.push_back(json{{"index", r.index},
                       {"t_start_s", r.t_start_s},
                       {"t_end_s", r.t_end_s},
                       {"azimuth_deg", number_or_null(r.azimuth_deg)},
                       {"elevation_deg", number_or_null(r.elevation_deg)},
                       {"distance_m", number_or_null(r.distance_m)},
                       {"peak_frames", r.peak_frames},
                       {"estimate_frames", r.estimate_frames},
                       {"estimate_median_deg", number_or_null(r.estimate_median_deg)},
                       {"peak_median_deg", number_or_null(r.peak_median_deg)},
                       {"estimate_median_distance_error_m", number_or_null(r.estimate_median_distance_error_m)},
                       {"peak_median_distance_error_m", number_or_null(r.peak_median_distance_error_m)}});
  }
  return out;
}

}  // namespace earshot::eval
