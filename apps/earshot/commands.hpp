// SPDX-License-Identifier: MIT
// The subcommands of the earshot program. Each returns the process exit code; errors are thrown as
// earshot::input_error (exit 2) or runtime_failure (exit 1) and printed by main().
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "earshot/config/settings.hpp"
#include "earshot/run/sink.hpp"

namespace earshot::cli {

struct run_args {
  std::string config, input, output = "-", jack_server, connect, bind = "127.0.0.1";
  std::string mqtt, mqtt_prefix, mqtt_cafile;  ///< --mqtt URL (docs/mqtt.md)
  bool jack = false, sector_maps = false, resample = false, realtime = false, print_config = false, no_progress = false;
  int serve_port = 0;
  // --ros (docs/ros.md)
  bool ros = false;
  std::string ros_namespace, ros_frame_id = "earshot";  ///< namespace empty: /earshot/<array.name>
  // --separate DIR (docs/contracts.md "Separated streams")
  std::string separate_dir, separate_method = "mvdr";
  double separate_rate = 16000.0;
  bool separate_no_postfilter = false;
  int track_ports = -1;  ///< --track-ports K with --jack (docs/jack.md "Track ports"); -1: 2 with --separate, else 0
};
struct simulate_args {
  std::string config, scene, output, truth;
  std::string images;  ///< --images DIR: each source's own image, DIR/image_<id>.wav
};
struct eval_args {
  std::string truth, estimates;
  std::vector<std::string> configs;  ///< one with --truth (optional); one per array with --suite
  std::string suite, work_dir;       ///< --suite DIR: render, run and score every scene for every config
  std::vector<std::string> scenes;   ///< --scene NAME: a subset of the suite
  bool json = false, azimuth_only = false;
  double estimate_settle_s = -1.0;  ///< < 0: the run's own average window
};
struct demo_args {
  std::string output_dir = "demo-output";
  bool realtime = false, no_view = false, no_serve = false;
};

/// --ros: the ROS 1 output (a started node), or nothing without --ros. Throws runtime_failure when no master
/// answers, input_error when the build has no ROS support.
std::unique_ptr<frame_sink> ros_output(const run_args& a, const settings& s);

/// The MQTT output for --mqtt (connected, its retained config published); null without --mqtt. Throws
/// input_error for a malformed URL or prefix or a build without MQTT, runtime_failure when the broker cannot be
/// reached. Made before the other sinks, so that a failed connection leaves no output file behind.
std::unique_ptr<frame_sink> make_mqtt_sink(const run_args& a, const settings& s);

/// --separate DIR: the separated streams' sink (run/separate_sink.hpp), or null without it. Throws input_error for
/// a bad --separate-rate, runtime_failure when DIR cannot be made.
/// With live_ports, made without --separate too (no files then: the streams for the JACK track ports only).
std::unique_ptr<frame_sink> make_separate_sink(const run_args& a, const settings& s, bool live_ports = false);

int command_run(const run_args& a, const std::atomic<bool>& stop);
int command_simulate(const simulate_args& a);
int command_eval(const eval_args& a);
int command_demo(const demo_args& a, const std::atomic<bool>& stop);

}  // namespace earshot::cli
