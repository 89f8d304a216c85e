// SPDX-License-Identifier: MIT
#include "earshot/run/queued_sink.hpp"

#include <chrono>

namespace earshot {

queued_sink::queued_sink(std::string name, line_consumer& consumer, std::size_t capacity, double drain_timeout_s)
    : name_(std::move(name)),
      consumer_(consumer),
      capacity_(capacity),
      drain_timeout_s_(drain_timeout_s),
      worker_([this] { work(); }) {}

queued_sink::~queued_sink() {
  {
    std::unique_lock lock(mutex_);
    drained_.wait_for(lock, std::chrono::duration<double>(drain_timeout_s_),
                      [this] { return queue_.empty() && !busy_; });
    closing_ = true;
  }
  wake_.notify_all();
  worker_.join();
}

void queued_sink::push(queued_line l) {
  {
    std::lock_guard lock(mutex_);
    if (l.type == "frame" && queue_.size() >= capacity_) {
      for (auto it = queue_.begin(); it != queue_.end(); ++it)
        if (it->type == "frame") {  // drop the oldest frame line
          queue_.erase(it);
          ++dropped_;
          break;
        }
    }
    queue_.push_back(std::move(l));
  }
  wake_.notify_one();
}

void queued_sink::work() {
  std::unique_lock lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return closing_ || !queue_.empty(); });
    if (queue_.empty()) return;  // closing, nothing left (what is left after the drain timeout is not delivered)
    if (closing_) {
      for (const auto& l : queue_)
        if (l.type == "frame") ++dropped_;
      queue_.clear();
      return;
    }
    queued_line l = std::move(queue_.front());
    queue_.pop_front();
    busy_ = true;
    lock.unlock();
    consumer_.consume(l);
    lock.lock();
    busy_ = false;
    if (l.type == "frame") ++delivered_;
    if (queue_.empty()) drained_.notify_all();
  }
}

void queued_sink::frame(const frame_record& r) { push(queued_line{"frame", r.json, r.line}); }

void queued_sink::counters(nlohmann::json& j) const {
  std::lock_guard lock(mutex_);
  j[name_ + "_delivered_frames"] = delivered_;
  j[name_ + "_dropped_frames"] = dropped_;
}

void queued_sink::add_stats(nlohmann::json& stats, bool final) {
  if (final) {
    std::unique_lock lock(mutex_);
    drained_.wait_for(lock, std::chrono::duration<double>(drain_timeout_s_),
                      [this] { return queue_.empty() && !busy_; });
  }
  counters(stats);
}

void queued_sink::add_end(nlohmann::json& end) { counters(end); }

void queued_sink::line(const output_line& l) { push(queued_line{l.json.value("type", ""), l.json, l.line}); }

std::uint64_t queued_sink::delivered_frames() const {
  std::lock_guard lock(mutex_);
  return delivered_;
}

std::uint64_t queued_sink::dropped_frames() const {
  std::lock_guard lock(mutex_);
  return dropped_;
}

}  // namespace earshot
