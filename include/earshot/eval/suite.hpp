// SPDX-License-Identifier: MIT
// `earshot eval --suite DIR --config C [--config C2 ...]` (issue 6, docs/eval.md "Scene suite"): every scene file of
// a folder is rendered for every array (sim::render, into a temporary folder), run through the pipeline
// (run_file) and scored (evaluate); one row per scene and array. Planar horizontal arrays (every microphone in one
// horizontal plane: up and down give the same delays) are scored by azimuth only, as `--azimuth-only` does.
// Not real-time code.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "earshot/config/settings.hpp"
#include "earshot/eval/eval.hpp"

namespace earshot::eval {

struct suite_options {
  /// Scene names (file names without .scene) to run; empty: every *.scene of the folder, in name order.
  std::vector<std::string> scenes;
  /// Where the renderings, truths and runs go; empty: a fresh temporary folder, removed at the end.
  std::string work_dir;
  /// Called before each scene x array is run (progress), with its 1-based index and the total.
  std::function<void(const std::string& scene, const std::string& array, int index, int total)> on_start;
};

struct suite_row {
  std::string scene;       ///< file name without .scene
  std::string array;       ///< config file name without .conf
  std::string conditions;  ///< from the truth: RT60, SNR, talkers, noise sources, e.g. "RT60 0.5 s, SNR 20 dB, 1 talker (tts), fan 6.1 dB below"
  report result;           ///< evaluate() with the array's radii, azimuth_only for planar horizontal arrays
  std::size_t frames = 0, active_frames = 0;  ///< frame lines, and those with active = true
  double render_s = 0, run_s = 0;             ///< wall time of rendering and of the run
};

/// True when every microphone lies within 1 mm of one horizontal plane (the array cannot tell up from down).
bool planar_horizontal(const settings& s);

/// Runs the suite. Throws input_error for a missing folder, an unknown scene name, or bad scene/config files
/// (naming the file), runtime_failure when the temporary folder cannot be written.
std::vector<suite_row> run_suite(const std::string& dir, const std::vector<std::string>& config_paths,
                                 const suite_options& opt);

/// One table, a row per scene x array: estimate median / p90 / share within 10 degrees (on the talkers' active
/// frames after the first n frames), detection rate, share of all frames active, the talkers' mean tracked share
/// and the tracks never assigned to a talker.
std::string suite_table(const std::vector<suite_row>& rows);
/// {"rows": [{scene, array, conditions, mode, frames, active_frames, active_fraction, render_s, run_s, report}]}
nlohmann::json suite_json(const std::vector<suite_row>& rows);

}  // namespace earshot::eval
