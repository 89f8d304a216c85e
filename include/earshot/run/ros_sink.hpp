// SPDX-License-Identifier: MIT
// The ROS 1 output of a run (docs/ros.md): a sink that publishes every frame on /earshot/<array>/{peak, tracks,
// tracks_info, frame, sector_maps} and the stats and end lines on .../stats, through earshot's ROS node
// (ros/ros_node.hpp, built as C++17). It sits behind a queued_sink named `ros` (stats lines carry
// ros_delivered_frames and ros_dropped_frames): the processing thread only queues each line; the queue's thread
// turns the frame line's JSON into the node's plain structs and publishes, and every master_check_interval_s
// asks the master whether it is still there. When it is not, earshot says so on stderr once and goes on: the
// run and its output file are not affected (stats and end lines carry `ros_master_lost`).
// Only in builds with ROS (EARSHOT_HAVE_ROS), in the module libearshot_ros.so. Not real-time code.
#pragma once

#include <memory>
#include <string>

#include "earshot/run/queued_sink.hpp"
#include "earshot/run/sink.hpp"

namespace earshot {

namespace ros_out {
class node;
}

struct ros_sink_options {
  std::string ns = "/earshot/earshot";  ///< the node's name and its topics' namespace
  std::string frame_id = "earshot";     ///< header.frame_id
  bool sector_maps = false;             ///< publish `sector_maps` (the frame lines carry them: --sector-maps)
  double master_check_interval_s = 1.0;
};

class ros_sink final : public frame_sink {
 public:
  /// Starts the node (throws runtime_failure when no master answers).
  explicit ros_sink(const ros_sink_options& opt);
  ~ros_sink() override;
  ros_sink(const ros_sink&) = delete;
  ros_sink& operator=(const ros_sink&) = delete;

  /// The stamps' start: the ROS time now (a frame's stamp is start + t).
  void start(const run_context& c) override;
  void frame(const frame_record& r) override { queue_.frame(r); }
  void add_stats(nlohmann::json& stats, bool final) override;
  void add_end(nlohmann::json& end) override;
  void line(const output_line& l) override { queue_.line(l); }

 private:
  class publisher;
  std::unique_ptr<ros_out::node> node_;
  std::unique_ptr<publisher> publisher_;
  queued_sink queue_;  // last: stops its thread before the publisher and the node go
};

/// The ROS module's table (libearshot_ros.so, which the program loads only for --ros: docs/architecture.md
/// "Modules"). Its factory throws as the constructor does.
struct ros_module {
  std::unique_ptr<frame_sink> (*make_sink)(const ros_sink_options& opt);
};

}  // namespace earshot

extern "C" {
extern const earshot::ros_module earshot_ros_module;
}
