// SPDX-License-Identifier: MIT
// `earshot fuse` (docs/fuse.md) and `earshot simulate` of a scene with several arrays (docs/scene.md "Several
// arrays"). Errors are thrown as for the other commands (input_error: exit 2, runtime_failure: exit 1).
#pragma once

#include <atomic>
#include <string>
#include <utility>
#include <vector>

#include "earshot/sim/scene.hpp"

namespace earshot::cli {

struct fuse_args {
  std::string mqtt, arrays, output = "-", cafile;
  double tolerance_s = 0.05, max_wait_s = 0.5, direction_sigma_deg = 3.0;
  bool until_end = false;
  /// --replay CONFIG FRAMES, per array: fuse recorded runs from files instead of a broker.
  std::vector<std::pair<std::string, std::string>> replay;
};

int command_fuse(const fuse_args& a, const std::atomic<bool>& stop);

/// simulate for a scene with array_N blocks: one audio file, truth and config per array (names with _<array>
/// before the extension of --output and --truth) and the world truth at --truth.
int command_simulate_arrays(const std::string& config, const sim::scene& sc, const std::string& output,
                            const std::string& truth);

/// Scales a rendering that would clip in an integer file to a peak of 0.9 (printing so); returns the gain.
double fit_full_scale(std::vector<float>& interleaved);

}  // namespace earshot::cli
