// SPDX-License-Identifier: MIT
// Built as C++17 (CMakeLists.txt): the ROS message headers do not compile as C++20.
#include "earshot/ros/ros_node.hpp"

#include <geometry_msgs/PointStamped.h>
#include <geometry_msgs/PoseArray.h>
#include <ros/ros.h>
#include <std_msgs/Float32MultiArray.h>
#include <std_msgs/String.h>

#include <atomic>
#include <cmath>
#include <map>
#include <stdexcept>

namespace earshot::ros_out {

namespace {

constexpr double deg = 3.14159265358979323846 / 180.0;

// The orientation of a pose that points from the array towards (azimuth, elevation): yaw about z, then pitch
// about the new y (negative elevation: a positive rotation about y turns +x towards -z).
geometry_msgs::Quaternion towards(double azimuth_deg, double elevation_deg) {
  const double y = azimuth_deg * deg / 2, p = -elevation_deg * deg / 2;
  geometry_msgs::Quaternion q;
  q.w = std::cos(y) * std::cos(p);
  q.x = -std::sin(y) * std::sin(p);
  q.y = std::cos(y) * std::sin(p);
  q.z = std::sin(y) * std::cos(p);
  return q;
}

// "/earshot/left_head" -> ("/earshot", "left_head"): ros::init takes a node name without slashes and the
// namespace apart.
std::pair<std::string, std::string> split_namespace(const std::string& ns) {
  if (ns.size() < 2 || ns.front() != '/' || ns.back() == '/')
    throw std::runtime_error("the ROS namespace '" + ns + "' must be absolute, e.g. /earshot/earshot");
  const std::size_t slash = ns.rfind('/');
  return {slash == 0 ? std::string("/") : ns.substr(0, slash), ns.substr(slash + 1)};
}

}  // namespace

struct node::impl {
  std::unique_ptr<ros::NodeHandle> handle;
  std::unique_ptr<ros::AsyncSpinner> spinner;
  ros::Publisher peak, tracks, tracks_info, frame, sector_maps, stats;
  std::string frame_id;
  std::atomic<std::int64_t> start_ns{0};
  // Reused between frames so that publishing allocates as little as it can.
  geometry_msgs::PointStamped peak_msg;
  geometry_msgs::PoseArray tracks_msg;
  std_msgs::String text_msg;
  std_msgs::Float32MultiArray maps_msg;
};

node::node(const node_options& opt) : impl_(std::make_unique<impl>()) {
  static bool initialised = false;  // roscpp is initialised once per process
  const auto [parent, name] = split_namespace(opt.ns);
  if (!initialised) {
    std::map<std::string, std::string> remappings{{"__ns", parent}};
    try {
      // No SIGINT handler: earshot's own ends the run with its stats and end lines. No anonymous name: the node
      // is /earshot/<array>, its private namespace the topics' (a second node of that name replaces the first).
      ros::init(remappings, name, ros::init_options::NoSigintHandler);
    } catch (const ros::Exception& e) {
      throw std::runtime_error(std::string("cannot start the ROS node: ") + e.what());
    }
    initialised = true;
  }
  // Calls to a master that went away give up after this long instead of retrying for ever (at shutdown).
  ros::master::setRetryTimeout(ros::WallDuration(0.5));
  if (!ros::master::check())
    throw std::runtime_error("no ROS master answers at " + ros::master::getURI() +
                             " (start roscore, or set ROS_MASTER_URI and ROS_IP)");
  impl_->handle = std::make_unique<ros::NodeHandle>("~");
  impl_->frame_id = opt.frame_id;
  auto& h = *impl_->handle;
  impl_->peak = h.advertise<geometry_msgs::PointStamped>("peak", 100);
  impl_->tracks = h.advertise<geometry_msgs::PoseArray>("tracks", 100);
  impl_->tracks_info = h.advertise<std_msgs::String>("tracks_info", 100);
  impl_->frame = h.advertise<std_msgs::String>("frame", 100);
  impl_->stats = h.advertise<std_msgs::String>("stats", 10);
  if (opt.sector_maps) impl_->sector_maps = h.advertise<std_msgs::Float32MultiArray>("sector_maps", 100);
  // Nothing earshot does needs callbacks; the spinner serves roscpp's own (logger level services).
  impl_->spinner = std::make_unique<ros::AsyncSpinner>(1);
  impl_->spinner->start();
  mark_start();
}

node::~node() {
  impl_->spinner->stop();
  impl_->peak.shutdown();
  impl_->tracks.shutdown();
  impl_->tracks_info.shutdown();
  impl_->frame.shutdown();
  impl_->stats.shutdown();
  impl_->sector_maps.shutdown();
  impl_->handle.reset();
  ros::shutdown();
}

void node::mark_start() { impl_->start_ns.store(static_cast<std::int64_t>(ros::Time::now().toNSec())); }

std::int64_t node::stamp_ns(double t_s) const noexcept {
  return impl_->start_ns.load() + static_cast<std::int64_t>(std::llround(t_s * 1e9));
}

void node::publish(const frame& f) {
  impl& m = *impl_;
  ros::Time stamp;
  stamp.fromNSec(static_cast<std::uint64_t>(stamp_ns(f.t_s)));

  m.peak_msg.header.stamp = stamp;
  m.peak_msg.header.frame_id = m.frame_id;
  m.peak_msg.point.x = f.peak.x;
  m.peak_msg.point.y = f.peak.y;
  m.peak_msg.point.z = f.peak.z;
  m.peak.publish(m.peak_msg);

  m.tracks_msg.header.stamp = stamp;
  m.tracks_msg.header.frame_id = m.frame_id;
  m.tracks_msg.poses.resize(f.tracks.size());
  for (std::size_t i = 0; i < f.tracks.size(); ++i) {
    const tracked_source& t = f.tracks[i];
    m.tracks_msg.poses[i].position.x = t.x;
    m.tracks_msg.poses[i].position.y = t.y;
    m.tracks_msg.poses[i].position.z = t.z;
    m.tracks_msg.poses[i].orientation = towards(t.azimuth_deg, t.elevation_deg);
  }
  m.tracks.publish(m.tracks_msg);

  m.text_msg.data = f.tracks_json;
  m.tracks_info.publish(m.text_msg);
  m.text_msg.data = f.frame_json;
  m.frame.publish(m.text_msg);

  if (m.sector_maps && f.num_heights > 0) {
    auto& dims = m.maps_msg.layout.dim;
    dims.resize(3);
    dims[0].label = "height";
    dims[0].size = f.num_heights;
    dims[0].stride = f.num_heights * f.num_sectors * f.num_fields;
    dims[1].label = "sector";
    dims[1].size = f.num_sectors;
    dims[1].stride = f.num_sectors * f.num_fields;
    dims[2].label = "field";
    dims[2].size = f.num_fields;
    dims[2].stride = f.num_fields;
    m.maps_msg.layout.data_offset = 0;
    m.maps_msg.data = f.sector_maps;
    m.sector_maps.publish(m.maps_msg);
  }
}

void node::publish_stats(const std::string& line) {
  impl_->text_msg.data = line;
  impl_->stats.publish(impl_->text_msg);
}

bool node::master_alive() { return ros::master::check(); }

std::string node::master_uri() const { return ros::master::getURI(); }

}  // namespace earshot::ros_out
