// SPDX-License-Identifier: MIT
// `earshot plot OUT.jsonl [--truth T.json] --output report.html [--png DIR]` (docs/viewer.md): the run's report as
// a self-contained HTML page (io/plot.hpp) and, with --png, its figures as PNG files rendered by headless Chromium.
#pragma once

#include <string>

namespace earshot::cli {

struct plot_args {
  std::string input, truth, output, png_dir;
};

/// Exit code 0; throws input_error (bad inputs, exit 2) or runtime_failure (Chromium, unwritable output, exit 1).
int command_plot(const plot_args& a);

}  // namespace earshot::cli
