// SPDX-License-Identifier: MIT
#include "earshot/run/ros_sink.hpp"

#include <atomic>
#include <chrono>
#include <iostream>
#include <stdexcept>

#include "earshot/core/error.hpp"
#include "earshot/ros/ros_node.hpp"

namespace earshot {

// On the queue's thread: the frame line's JSON (docs/output.md) to the node's structs, and the master check.
class ros_sink::publisher final : public line_consumer {
 public:
  publisher(ros_out::node& n, double check_interval_s) : node_(n), check_interval_s_(check_interval_s) {}

  void consume(const queued_line& l) override {
    check_master();
    if (l.type == "frame")
      publish_frame(l);
    else
      node_.publish_stats(l.line);
  }

  bool master_lost() const noexcept { return lost_.load(); }

 private:
  void check_master() {
    const auto now = std::chrono::steady_clock::now();
    if (lost_.load() || now - last_check_ < std::chrono::duration<double>(check_interval_s_)) return;
    last_check_ = now;
    if (node_.master_alive()) return;
    lost_.store(true);
    std::cerr << "earshot: the ROS master at " << node_.master_uri()
              << " no longer answers; earshot goes on localising (the output file is complete) and publishes "
                 "only to subscribers already connected\n";
  }

  void publish_frame(const queued_line& l) {
    const nlohmann::json& j = l.json;
    f_.t_s = j.value("t", 0.0);
    const nlohmann::json& p = j.at("peak");
    f_.peak = {p.at("x").get<double>(),       p.at("y").get<double>(),         p.at("z").get<double>(),
               p.at("azimuth").get<double>(), p.at("elevation").get<double>(), p.value("energy", 0.0)};
    const nlohmann::json& tracks = j.at("tracks");
    f_.tracks.clear();
    for (const nlohmann::json& t : tracks)
      f_.tracks.push_back({t.at("id").get<long long>(), t.at("x").get<double>(), t.at("y").get<double>(),
                           t.at("z").get<double>(), t.at("azimuth").get<double>(), t.at("elevation").get<double>(),
                           t.value("activity", 0.0)});
    f_.tracks_json = nlohmann::json{
        {"frame", j.value("frame", std::int64_t{0})},
        {"t", f_.t_s},
        {"stamp_ns", node_.stamp_ns(f_.t_s)},
        {"tracks",
         tracks}}.dump();
    f_.frame_json = l.line;
    f_.sector_maps.clear();
    f_.num_heights = f_.num_sectors = f_.num_fields = 0;
    if (const auto maps = j.find("sector_maps"); maps != j.end() && maps->is_array() && !maps->empty()) {
      f_.num_heights = static_cast<std::uint32_t>(maps->size());
      for (const nlohmann::json& layer : *maps) {
        const nlohmann::json& sectors = layer.at("values");
        f_.num_sectors = static_cast<std::uint32_t>(sectors.size());
        for (const nlohmann::json& cells : sectors) {
          f_.num_fields = static_cast<std::uint32_t>(cells.size());
          for (const nlohmann::json& v : cells) f_.sector_maps.push_back(v.get<float>());
        }
      }
    }
    node_.publish(f_);
  }

  ros_out::node& node_;
  double check_interval_s_;
  std::chrono::steady_clock::time_point last_check_ = std::chrono::steady_clock::now();
  std::atomic<bool> lost_{false};
  ros_out::frame f_;  // reused between frames
};

namespace {
std::unique_ptr<ros_out::node> start_node(const ros_sink_options& opt) {
  try {
    return std::make_unique<ros_out::node>(ros_out::node_options{opt.ns, opt.frame_id, opt.sector_maps});
  } catch (const std::runtime_error& e) {
    throw runtime_failure(std::string("--ros: ") + e.what());
  }
}
}  // namespace

ros_sink::ros_sink(const ros_sink_options& opt)
    : node_(start_node(opt)),
      publisher_(std::make_unique<publisher>(*node_, opt.master_check_interval_s)),
      queue_("ros", *publisher_) {}

ros_sink::~ros_sink() = default;

void ros_sink::start(const run_context& c) {
  node_->mark_start();
  queue_.start(c);
}

void ros_sink::add_stats(nlohmann::json& stats, bool final) {
  queue_.add_stats(stats, final);
  stats["ros_master_lost"] = publisher_->master_lost();
}

void ros_sink::add_end(nlohmann::json& end) {
  queue_.add_end(end);
  end["ros_master_lost"] = publisher_->master_lost();
}

}  // namespace earshot

namespace {

std::unique_ptr<earshot::frame_sink> make_ros_sink(const earshot::ros_sink_options& opt) {
  return std::make_unique<earshot::ros_sink>(opt);
}

}  // namespace

extern "C" const earshot::ros_module earshot_ros_module = {make_ros_sink};
