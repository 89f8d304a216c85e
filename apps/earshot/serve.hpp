// SPDX-License-Identifier: MIT
// Glue between the CLI and the network server (io/net_server.hpp): starts it for a run or the demo, prints the
// URL, and feeds it from the processing thread's per-frame hook; adds its drop counters to the stats lines. One
// feed serves both kinds of run: file runs and the demo (run_options, one stats line) and live JACK runs
// (jack_run_options, a stats line at start, once per second and at the end).
#pragma once

#include <functional>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "earshot/io/net_server.hpp"
#include "earshot/pipeline/run.hpp"

namespace earshot::cli {

/// Starts serving on bind:port (port 0: any free port); prints "earshot: viewer at http://..." on stderr.
std::unique_ptr<net_server> start_server(const settings& s, const std::string& bind, int port);

/// What a run calls to serve: on_frame after each frame line (queues it for /frames and /events without
/// waiting for any client), on_stats with each stats line (adds the per-client drops and the publishing costs so
/// far; with final = true it first closes the server, letting clients drain, so the counts are the final ones).
struct server_feed {
  std::function<void(const frame_result&, const pipeline&)> on_frame;
  std::function<void(nlohmann::json& stats, bool final)> on_stats;
};
/// The feed of `server`; `server` must outlive it. sector_maps: /frames lines carry the sector maps.
server_feed make_server_feed(net_server& server, bool sector_maps);

/// For a file run or the demo: chains make_server_feed into opt.on_frame (keeping any callback already there)
/// and opt.on_stats (its one stats line is the final one).
void feed_server(run_options& opt, net_server& server, bool sector_maps);

}  // namespace earshot::cli
