// SPDX-License-Identifier: MIT
// Starts the viewer's HTTP server (io/net_server.hpp) for a run or the demo and prints its URL; the run feeds it
// through a server_sink (run/server_sink.hpp).
#pragma once

#include <memory>
#include <string>

#include "earshot/io/net_server.hpp"
#include "earshot/pipeline/pipeline.hpp"

namespace earshot::cli {

/// Starts serving on bind:port (port 0: any free port) the configuration and grid of `pipe`; prints
/// "earshot: viewer at http://..." on stderr.
std::unique_ptr<net_server> start_server(const pipeline& pipe, const std::string& bind, int port);

}  // namespace earshot::cli
