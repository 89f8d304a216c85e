// SPDX-License-Identifier: MIT
#include "jack_commands.hpp"

#include <algorithm>
#include <cstdlib>
#include <iostream>

#include "earshot/io/json_lines.hpp"
#ifdef EARSHOT_HAVE_JACK
#include "earshot/capture/jack_source.hpp"
#include "serve.hpp"
#endif

namespace earshot::cli {

#ifdef EARSHOT_HAVE_JACK

int command_run_jack(const run_args& a, const settings& s, const std::atomic<bool>& stop) {
  line_writer out(a.output);
  jack_options jo;
  jo.server_name = a.jack_server;
  jo.connect = a.connect;
  jo.resample = a.resample;
  jack_run_options o;
  o.sector_maps = a.sector_maps;
  o.stop = &stop;
  // Test hook: slow the processing thread down (milliseconds per frame) so the ring overflows.
  if (const char* slow = std::getenv("EARSHOT_TEST_SLOW_MS")) o.test_slow_ms = std::max(0, std::atoi(slow));
  o.on_notice = [](const std::string& m) { std::cerr << "earshot: " << m << "\n"; };
  // --serve PORT: the same server and feed as a file run (serve.hpp), fed from the processing thread after each
  // frame line; the final stats line closes it. It is destroyed after run_jack returns or throws.
  std::unique_ptr<net_server> server;
  if (a.serve_port > 0) {
    server = start_server(s, a.bind, a.serve_port);
    server_feed feed = make_server_feed(*server, a.sector_maps);
    o.on_frame = std::move(feed.on_frame);
    o.on_stats = std::move(feed.on_stats);
  }
  const jack_run_summary sum = run_jack(s, jo, out, o);
  if (sum.server_shutdown) {
    std::cerr << "earshot: failure: the JACK server" << (a.jack_server.empty() ? "" : " '" + a.jack_server + "'")
              << " went away (shut down or killed); " << sum.frames
              << " frames written, the output ends with its stats and end lines (reason server_shutdown)\n";
    return 1;
  }
  return 0;
}

int command_ports(const std::string& jack_server) {
  for (const auto& p : list_capture_ports(jack_server)) std::cout << p << "\n";
  std::cout.flush();
  return 0;
}

#else

namespace {
int no_jack(const char* what) {
  std::cerr << "earshot " << what << ": this build has no JACK support (install libjack-jackd2-dev, or run "
            << "scripts/setup.sh, and rebuild)\n";
  return 2;
}
}  // namespace

int command_run_jack(const run_args&, const settings&, const std::atomic<bool>&) { return no_jack("run --jack"); }
int command_ports(const std::string&) { return no_jack("ports"); }

#endif

}  // namespace earshot::cli
