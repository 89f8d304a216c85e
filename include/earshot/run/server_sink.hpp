// SPDX-License-Identifier: MIT
// Feeds the viewer's HTTP server (io/net_server.hpp) from a run: each frame's line, as built once by the runner,
// goes to /frames; the compact /events object (the line plus the quantised energies of every grid point and the
// sector maps) is built only while some client follows /events, at most 50 per second of wall time (a token
// bucket with bursts of 10: every frame of a paced run, a sample of a file processed faster than real time).
// Never waits for a client (the server's per-client queues drop the oldest). Adds to each stats line the drops
// per client and what publishing cost the processing thread, measured on that thread: its CPU time per frame
// (CLOCK_THREAD_CPUTIME_ID), the wall and CPU time of this sink's frame() and the voluntary context switches
// inside it (each one a wait), and frame_json_built, the frame lines built so far in the process (one per frame).
// The final stats line closes the server first (clients drain what is queued), so its counts are final.
#pragma once

#include <chrono>
#include <cstdint>

#include "earshot/io/net_server.hpp"
#include "earshot/run/sink.hpp"

namespace earshot {

class server_sink final : public frame_sink {
 public:
  /// `server` must outlive the sink.
  explicit server_sink(net_server& server) : server_(server) {}
  void frame(const frame_record& r) override;
  void add_stats(nlohmann::json& stats, bool final) override;

 private:
  net_server& server_;
  std::chrono::steady_clock::time_point last_{};
  double tokens_ = 10;
  std::int64_t skipped_ = 0;
  std::int64_t frames_ = 0, first_cpu_ns_ = 0, last_cpu_ns_ = 0, hook_wall_ns_ = 0, hook_cpu_ns_ = 0, hook_max_ns_ = 0;
  long hook_waits_ = 0;
};

}  // namespace earshot
