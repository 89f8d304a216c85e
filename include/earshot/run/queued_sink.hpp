// SPDX-License-Identifier: MIT
// A sink for outputs that may be slow or stall (a network peer: a broker, a ROS subscriber): the processing
// thread only copies each line into a bounded queue and returns; a thread of the sink's own hands the lines to
// the consumer in order. When the queue is full the oldest frame line is dropped and counted (stats and end
// lines are never dropped). The final stats line waits up to drain_timeout_s for the queue to empty, so that
// its counts are final; the stats lines carry `<name>_delivered_frames` and `<name>_dropped_frames`, and so does
// the end line. Not real-time code.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "earshot/run/sink.hpp"

namespace earshot {

/// One line as the consumer gets it: a copy, owned by the queue.
struct queued_line {
  std::string type;  ///< "frame", "stats", "end"
  nlohmann::json json;
  std::string line;
};

/// What a queued_sink delivers to, on the sink's own thread.
class line_consumer {
 public:
  virtual ~line_consumer() = default;
  virtual void consume(const queued_line& l) = 0;
};

class queued_sink final : public frame_sink {
 public:
  /// `name` prefixes the counters in stats lines; `consumer` must outlive the sink.
  queued_sink(std::string name, line_consumer& consumer, std::size_t capacity = 256, double drain_timeout_s = 2.0);
  ~queued_sink() override;
  queued_sink(const queued_sink&) = delete;
  queued_sink& operator=(const queued_sink&) = delete;

  void frame(const frame_record& r) override;
  void add_stats(nlohmann::json& stats, bool final) override;
  void add_end(nlohmann::json& end) override;
  void line(const output_line& l) override;

  std::uint64_t delivered_frames() const;
  std::uint64_t dropped_frames() const;

 private:
  void push(queued_line l);
  void work();
  void counters(nlohmann::json& j) const;

  std::string name_;
  line_consumer& consumer_;
  std::size_t capacity_;
  double drain_timeout_s_;
  mutable std::mutex mutex_;
  std::condition_variable wake_, drained_;
  std::deque<queued_line> queue_;
  bool busy_ = false, closing_ = false;
  std::uint64_t delivered_ = 0, dropped_ = 0;
  std::thread worker_;
};

}  // namespace earshot
