// SPDX-License-Identifier: MIT
#include "earshot/run/server_sink.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <ctime>

#include "earshot/io/json_lines.hpp"

namespace earshot {

namespace {

std::int64_t thread_cpu_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

long voluntary_switches() noexcept {
  rusage ru{};
  getrusage(RUSAGE_THREAD, &ru);
  return ru.ru_nvcsw;
}

}  // namespace

void server_sink::frame(const frame_record& r) {
  const std::int64_t cpu0 = thread_cpu_ns();
  const long waits0 = voluntary_switches();
  const auto wall0 = std::chrono::steady_clock::now();
  if (frames_ == 0) first_cpu_ns_ = cpu0;
  if (server_.has_stream_clients()) {  // nobody follows a stream: nothing to send
    std::string event;
    if (server_.has_event_clients()) {
      const auto now = std::chrono::steady_clock::now();
      if (last_ != std::chrono::steady_clock::time_point{})
        tokens_ = std::min(10.0, tokens_ + 50.0 * std::chrono::duration<double>(now - last_).count());
      last_ = now;
      if (tokens_ >= 1.0) {
        tokens_ -= 1.0;
        event = viewer_event_json(r.json, r.pipe);
      } else {
        ++skipped_;
      }
    }
    server_.publish(r.line, event);
  }
  const std::int64_t wall_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - wall0).count();
  const std::int64_t cpu1 = thread_cpu_ns();
  hook_waits_ += voluntary_switches() - waits0;
  hook_wall_ns_ += wall_ns;
  hook_max_ns_ = std::max(hook_max_ns_, wall_ns);
  hook_cpu_ns_ += cpu1 - cpu0;
  last_cpu_ns_ = cpu1;
  ++frames_;
}

void server_sink::add_stats(nlohmann::json& stats, bool final) {
  stats["net_events_skipped"] = skipped_;
  const auto ms = [](std::int64_t ns, std::int64_t n) { return n > 0 ? round_to(1e-6 * ns / n, 1e-5) : 0.0; };
  stats["pipeline_thread_cpu_ms_per_frame"] = ms(last_cpu_ns_ - first_cpu_ns_, frames_ - 1);
  stats["net_publish_ms_per_frame"] = ms(hook_wall_ns_, frames_);
  stats["net_publish_cpu_ms_per_frame"] = ms(hook_cpu_ns_, frames_);
  stats["net_publish_max_ms"] = ms(hook_max_ns_, 1);
  stats["net_publish_waits"] = hook_waits_;
  stats["frame_json_built"] = frame_json_count();
  if (final) server_.close();
  const nlohmann::json st = server_.stats();
  stats["net_dropped_frames"] = st["net_dropped_frames"];
  stats["net_clients_served"] = st["clients_served"];
  stats["net_clients"] = st["clients"];
}

}  // namespace earshot
