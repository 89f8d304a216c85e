// SPDX-License-Identifier: MIT
#include "jack_commands.hpp"

#include <algorithm>
#include <cstdlib>
#include <iostream>

#ifdef EARSHOT_HAVE_JACK
#include "earshot/capture/jack_source.hpp"
#include "earshot/run/json_lines_sink.hpp"
#include "earshot/run/runner.hpp"
#include "earshot/run/separate_sink.hpp"
#include "earshot/run/server_sink.hpp"
#include "modules.hpp"
#include "serve.hpp"
#endif

namespace earshot::cli {

#ifdef EARSHOT_HAVE_JACK

int command_run_jack(const run_args& a, const settings& s, const std::atomic<bool>& stop) {
  runner r(s);  // the pipeline first: building it takes a while, and the ring would fill meanwhile
  const std::unique_ptr<frame_sink> ros = ros_output(a, s);  // --ros: the node too (it registers with the master)
  jack_options jo;
  jo.server_name = a.jack_server;
  jo.connect = a.connect;
  jo.resample = a.resample;
  jo.track_ports = a.track_ports >= 0 ? a.track_ports : (a.separate_dir.empty() ? 0 : 2);
  const auto& jack = load_module<jack_module>("jack", diagnostic{"--jack", 0, 0, "", "", ""});
  track_feed* tracks = nullptr;
  const std::unique_ptr<frame_source> source =
      jack.make_source(s, jo, [](const std::string& m) { std::cerr << "earshot: " << m << "\n"; }, &tracks);
  run_options opt;
  opt.sector_maps = a.sector_maps;
  opt.stop = &stop;
  // Test hook: slow the processing thread down (milliseconds per frame) so the ring overflows.
  if (const char* slow = std::getenv("EARSHOT_TEST_SLOW_MS")) opt.test_slow_ms = std::max(0, std::atoi(slow));
  const std::unique_ptr<frame_sink> mqtt = make_mqtt_sink(a, s);
  json_lines_sink out(a.output);
  r.add_sink(out);
  if (ros) r.add_sink(*ros);
  if (mqtt) r.add_sink(*mqtt);
  // --separate DIR: written at the end; --track-ports: the streams on earshot:track_1..K. Added before the other
  // sinks' frames are made: it sets the tracks' slots (sink.hpp annotate).
  const std::unique_ptr<frame_sink> separate = make_separate_sink(a, s, jo.track_ports > 0);
  if (separate) {
    if (tracks != nullptr) static_cast<separate_sink&>(*separate).set_ports(tracks);
    r.add_sink(*separate);
  }
  std::unique_ptr<net_server> server;  // --serve PORT: served as a file run is
  std::unique_ptr<server_sink> serve;
  if (a.serve_port > 0) {
    server = start_server(r.pipe(), a.bind, a.serve_port);
    serve = std::make_unique<server_sink>(*server);
    r.add_sink(*serve);
  }
  const run_summary sum = r.run(*source, opt);
  if (sum.end_reason == "server_shutdown") {
    std::cerr << "earshot: failure: the JACK server" << (a.jack_server.empty() ? "" : " '" + a.jack_server + "'")
              << " went away (shut down or killed); " << sum.frames
              << " frames written, the output ends with its stats and end lines (reason server_shutdown)\n";
    return 1;
  }
  return 0;
}

int command_ports(const std::string& jack_server) {
  const auto& jack = load_module<jack_module>("jack", diagnostic{"ports", 0, 0, "", "", ""});
  for (const auto& p : jack.list_capture_ports(jack_server)) std::cout << p << "\n";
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
