// SPDX-License-Identifier: MIT
// The JACK side of the earshot program: `earshot run --jack` and `earshot ports`. Without JACK support in the
// build (no EARSHOT_HAVE_JACK) both print that and return 2.
#pragma once

#include <atomic>
#include <string>

#include "commands.hpp"
#include "earshot/config/settings.hpp"

namespace earshot::cli {

/// `earshot run --jack`: exit 0 after SIGINT/SIGTERM, 1 when the server went away.
int command_run_jack(const run_args& a, const settings& s, const std::atomic<bool>& stop);
/// `earshot ports`: the server's capture ports, one per line.
int command_ports(const std::string& jack_server);

}  // namespace earshot::cli
