// SPDX-License-Identifier: MIT
// `earshot plot` (issue 5): a self-contained HTML report of one run, with the paper's Fig. 7 (3-D trajectory of
// the estimate, colour by energy, marker size by time) and Fig. 8 (x, y, z, azimuth, elevation, distance against
// time, truth overlaid), the tracks and the sector maps over time; and the same figures as PNG files, rendered
// by headless Chromium. In: a run's JSON Lines (docs/output.md) and optionally a simulator truth (docs/scene.md
// "Truth"); positions in the array frame (core/geometry.hpp), metres and degrees. Not real-time code.
// Errors: input_error for unreadable or malformed inputs (every problem with file, line, key, value and what was
// expected), runtime_failure for Chromium problems.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace earshot::plot {

/// Reads and checks the run (and the truth, when truth_path is not empty) into the page's data object:
/// {"run", "truth_file", "frames", "hop_s", "estimate": {"t","frame","x","y","z","azimuth","elevation",
/// "distance","energy"} (frames with a non-null estimate only; energy = the frame's peak energy or null),
/// "tracks": [{"id","t","x","y","z","azimuth","elevation","distance"}], "sector_maps": null or
/// {"heights","num_sectors","num_fields","t","q8": [layer][frame][sector] (max over distance fields, 0..255)},
/// "truth": null or {"sources": [{"id","t","x","y","z","azimuth","elevation","distance","changes","active"}],
/// "mics": [[x,y,z]...]}}. Every number is finite.
nlohmann::json load_report_data(const std::string& jsonl_path, const std::string& truth_path);

/// The page: `page_template` with {{EARSHOT_PLOT_TITLE}}, {{EARSHOT_PLOT_DATA}} and {{EARSHOT_PLOT_SCRIPT}}
/// replaced (the data as inline JSON, "<" escaped so it cannot end its script element).
std::string report_html(const nlohmann::json& data, std::string_view page_template, std::string_view script);

/// Headless Chromium: $EARSHOT_CHROMIUM, else chromium or chromium-browser on PATH. Empty when none is found.
std::string find_chromium();

/// Renders `html_path` (a page made by report_html) in headless Chromium and writes each figure as
/// DIR/<figure>.png (DIR is created). Returns the files written. Throws runtime_failure when Chromium is missing,
/// fails, or takes longer than timeout_s.
std::vector<std::string> write_pngs(const std::string& html_path, const std::string& dir, double timeout_s = 120.0);

}  // namespace earshot::plot
