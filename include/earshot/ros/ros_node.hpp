// SPDX-License-Identifier: MIT
// earshot's ROS 1 node (docs/ros.md): publishes each frame on topics under one namespace (/earshot/<array>).
// The ROS message headers do not compile as C++20, so the node is built as C++17 (src/ros/ros_node.cpp) and this
// header is its whole boundary: plain structs, no ROS header and no project header, valid C++17 and C++20.
// Positions in the array frame: metres; times in seconds from the start of the input (the frame line's `t`).
// Not real-time code: publish() serialises and sends messages (call it from one thread, e.g. a queued sink's).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace earshot::ros_out {

/// One located point (the frame's peak): metres, and its normalised SRP energy.
struct point {
  double x = 0, y = 0, z = 0;
  double azimuth_deg = 0, elevation_deg = 0;
  double energy = 0;
};

/// One tracked source.
struct tracked_source {
  long long id = 0;
  double x = 0, y = 0, z = 0;
  double azimuth_deg = 0, elevation_deg = 0;
  double activity = 0;  ///< probability that it sounds now, [0, 1]
};

/// One frame, as the node publishes it.
struct frame {
  double t_s = 0;  ///< centre of the analysis frame, seconds from the start of the input
  point peak;
  std::vector<tracked_source> tracks;  ///< in order of id
  std::string tracks_json;             ///< `tracks_info`: {"frame","t","stamp_ns","tracks":[the line's tracks]}
  std::string frame_json;              ///< the frame line (docs/output.md)
  /// Sector maps, only when the run has them: heights x sectors x fields, row-major, values in [0, 1].
  std::vector<float> sector_maps;
  std::uint32_t num_heights = 0, num_sectors = 0, num_fields = 0;
};

struct node_options {
  std::string ns = "/earshot/earshot";  ///< the node's name and private namespace: topics are ns + "/peak" ...
  std::string frame_id = "earshot";     ///< header.frame_id of the stamped messages
  bool sector_maps = false;             ///< advertise `sector_maps`
};

/// The node. ROS_MASTER_URI, ROS_IP / ROS_HOSTNAME come from the environment, as for every ROS node.
class node {
 public:
  /// Initialises roscpp (once per process), checks that the master answers, advertises the topics and records
  /// the ROS time now as the start of the stamps. Throws std::runtime_error when there is no master.
  explicit node(const node_options& opt);
  ~node();
  node(const node&) = delete;
  node& operator=(const node&) = delete;

  /// Sets the start of the stamps to the ROS time now: a frame's stamp is start + t_s.
  void mark_start();
  /// The stamp of a frame at t_s: start + t_s, nanoseconds of ROS time.
  std::int64_t stamp_ns(double t_s) const noexcept;
  void publish(const frame& f);
  /// A stats or end line, on `stats`.
  void publish_stats(const std::string& line);
  /// Whether the master answers now (one XML-RPC call: not per frame).
  bool master_alive();
  /// The master's URI, as configured.
  std::string master_uri() const;

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

}  // namespace earshot::ros_out
