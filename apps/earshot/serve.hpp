// SPDX-License-Identifier: MIT
// Glue between the CLI and the network server (io/net_server.hpp): starts it for a run or the demo, prints the
// URL, and feeds it from run_options::on_frame; adds its drop counters to the stats line.
#pragma once

#include <memory>
#include <string>

#include "earshot/io/net_server.hpp"
#include "earshot/pipeline/run.hpp"

namespace earshot::cli {

/// Starts serving on bind:port (port 0: any free port); prints "earshot: viewer at http://..." on stderr.
std::unique_ptr<net_server> start_server(const settings& s, const std::string& bind, int port);
/// Chains the server into opt.on_frame (keeping any callback already there) and opt.on_stats.
void feed_server(run_options& opt, net_server& server, bool sector_maps);

}  // namespace earshot::cli
