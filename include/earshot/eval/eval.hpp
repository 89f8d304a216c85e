// SPDX-License-Identifier: MIT
// `earshot eval`: scores a run's JSON Lines against a simulator truth (docs/scene.md "Truth", docs/eval.md).
// Direction error in degrees on active frames (median, p90, share within 10 degrees), distance error, detection
// rate, false activity on silence, for `peak` and for `estimate`; and a per-position breakdown for `earshot demo`.
// Tracks (the frame lines' `tracks`) against a truth with several sources: per source the detection rate (a track
// within the gate, best one-to-one assignment per frame), the assigned track's direction error and id switches;
// false tracks per minute of truth silence; mean OSPA (LOCATA's measures).
// Inputs: truth JSON (positions in the array frame, core/geometry.hpp), frame lines with t = frame centre (s).
// Throws earshot::input_error for malformed truth or lines. Not real-time code.
#pragma once

#include <cstddef>
#include <istream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "earshot/core/geometry.hpp"
#include "earshot/io/run_reader.hpp"

namespace earshot::eval {

struct options {
  /// Length (s) of the window centred on a frame's t: when a change of a truth position lies inside
  /// [t - peak_settle_s / 2, t + peak_settle_s / 2], the frame is not scored for `peak` (its analysis window
  /// holds two positions). < 0: the run's frame_s from its end line, or 0.1 s when the end line lacks it.
  double peak_settle_s = -1.0;
  /// Seconds after a change of the truth position during which `estimate` (an average over the last n frames)
  /// is not scored; the peak window before the change is skipped too. < 0: average_n * hop_s + frame_s / 2 from
  /// the run's end line, or 1 s when it lacks them.
  double estimate_settle_s = -1.0;
  /// Radii of the grid spheres; when given, the share of scored frames whose position lies on the sphere nearest
  /// the truth distance is reported.
  std::vector<double> radii_m;
  /// Planar arrays (up/down ambiguity): direction error = |wrapped azimuth difference| in degrees.
  bool azimuth_only = false;
  /// Line arrays: when non-zero, direction error = |angle(est, axis) - angle(truth, axis)| in degrees.
  /// Exclusive with azimuth_only.
  vec3 line_axis{};
  /// A frame is truth-silent only when no source is active and t is at least this far (s) from every edge of
  /// every active interval.
  double silence_margin_s = 0.1;
  /// Tracks: a track and a source are assigned only when the direction error is at most this (degrees).
  double track_gate_deg = 30.0;
  /// Tracks: after a change of a source's position (hop motion), its frames in [c - w/2, c + track_settle_s) are
  /// not scored (w as for `peak`).
  double track_settle_s = 0.5;
  /// OSPA distance: cutoff c (degrees) and order p.
  double ospa_cutoff_deg = 30.0;
  double ospa_order = 1.0;
  /// Names used in error messages (file paths as given to the CLI).
  std::string truth_name = "truth";
  std::string estimates_name = "estimates";
};

/// How honest a written distance uncertainty (`distance_sigma`) is: the share of the frames that carry one whose
/// distance error lies within one and within two sigmas (an honest Gaussian sigma: about 68 % and 95 %).
struct distance_coverage {
  std::size_t count = 0;      ///< scored frames with a distance_sigma
  double median_sigma_m = 0;  ///< 0 when count == 0
  double within_1_sigma = 0, within_2_sigma = 0;
};

struct error_summary {
  std::size_t count = 0;           ///< frames scored
  std::size_t settle_skipped = 0;  ///< frames not scored because a change of position was too close
  double median_deg = 0, p90_deg = 0, within_10_deg = 0;  ///< share in [0, 1]; 0 when count == 0
  double median_distance_error_m = 0;
  double right_sphere = -1;    ///< share in [0, 1]; -1 when radii were not given
  distance_coverage distance;  ///< the written distance_sigma against the distance error
};

/// Tracking scores of one truth source.
struct track_source_score {
  int id = 0;                          ///< truth source id
  std::size_t active_frames = 0;       ///< frames where the source is active (outside settle windows)
  std::size_t tracked_frames = 0;      ///< of those, frames where a track was assigned to it
  double detection_rate = 0;           ///< tracked / active; 0 when there are no active frames
  double median_deg = 0, p90_deg = 0;  ///< direction error of the assigned track; 0 when never tracked
  double median_distance_error_m = 0;  ///< of the assigned track; 0 when never tracked
  distance_coverage distance;          ///< its distance_sigma against that error
  std::size_t id_switches = 0;         ///< changes of the assigned track's id from one tracked frame to the next
  std::vector<long long> track_ids;    ///< the ids assigned to it, in order of first assignment
};

struct track_report {
  std::vector<track_source_score> sources;  ///< in the order of the truth
  std::size_t frames_with_tracks = 0;       ///< frames with at least one track
  std::size_t distinct_tracks = 0;          ///< distinct track ids in the run
  std::size_t unassigned_tracks = 0;        ///< track ids never assigned to a source
  std::size_t false_tracks = 0;             ///< track ids seen on truth-silent frames and never assigned to a source
  double silent_minutes = 0;                ///< truth-silent frames times the hop, in minutes
  double false_tracks_per_minute = 0;       ///< false_tracks / silent_minutes; 0 without silent frames
  std::size_t ospa_frames = 0;              ///< frames in the OSPA mean (all frames)
  double ospa_deg = 0;                      ///< mean over frames of OSPA(active truth sources, tracks)
  double ospa_cutoff_deg = 30, ospa_order = 1;
};

struct report {
  std::size_t frames = 0;
  std::size_t truth_active_frames = 0;
  std::size_t truth_silent_frames = 0;
  double detection_rate = 0;   ///< share of truth-active frames with active = true; 0 when there are none
  double false_activity = 0;   ///< share of truth-silent frames with active = true; 0 when there are none
  error_summary peak;          ///< over truth-active frames flagged active
  error_summary estimate;      ///< over truth-active frames flagged active with a non-null estimate
  error_summary refined;       ///< as peak, for the refined maximum (between grid points)
  std::string mode = "angle";  ///< direction error: "angle" (3-D), "azimuth" or "axis"
  double peak_settle_s = 0;    ///< effective windows used
  double estimate_settle_s = 0;
  track_report tracks;  ///< the frame lines' `tracks` against the truth sources
  /// All fields, snake_case keys; statistics of an empty set (and rates with no frames) are null, never NaN.
  nlohmann::json to_json() const;
  /// A table for a person.
  std::string to_table() const;
};

report evaluate(const nlohmann::json& truth, std::istream& estimates_jsonl, const options& opt);
/// The same on a run already read and checked (io/run_reader.hpp).
report evaluate(const nlohmann::json& truth, const io::run_output& run, const options& opt);

/// One segment between changes of source 1's position (the source with id 1, else the first source).
struct position_row {
  std::size_t index = 0;  ///< 1-based
  double t_start_s = 0, t_end_s = 0;
  double azimuth_deg = 0, elevation_deg = 0, distance_m = 0;   ///< truth, at the segment's midpoint
  std::size_t peak_frames = 0, estimate_frames = 0;            ///< frames scored in the segment
  std::optional<double> estimate_median_deg, peak_median_deg;  ///< empty when no frame was scored
  std::optional<double> estimate_median_distance_error_m, peak_median_distance_error_m;
};

/// Per-position breakdown (`earshot demo`): frames are scored as in evaluate(), but against source 1 only and
/// only where source 1 is active.
std::vector<position_row> per_position(const nlohmann::json& truth, std::istream& jsonl, const options& opt);
std::string per_position_table(const std::vector<position_row>& rows);
nlohmann::json per_position_json(const std::vector<position_row>& rows);

}  // namespace earshot::eval
