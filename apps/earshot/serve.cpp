// SPDX-License-Identifier: MIT
#include "serve.hpp"

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>

namespace earshot::cli {

namespace {

std::string viewer_dir() {
  if (const char* env = std::getenv("EARSHOT_VIEWER_DIR"); env && *env) return env;
#ifdef EARSHOT_VIEWER_DIR
  return EARSHOT_VIEWER_DIR;
#else
  return "viewer";
#endif
}

}  // namespace

std::unique_ptr<net_server> start_server(const settings& s, const std::string& bind, int port) {
  net_server_options o;
  o.bind_address = bind;
  o.port = port;
  o.viewer_dir = viewer_dir();
  const sphere_grid grid(s.radii_m, s.recursion_depth);
  const sector_mapper sectors(s, grid);
  auto server = std::make_unique<net_server>(o, viewer_config_json(s, grid, sectors));
  if (!std::filesystem::exists(o.viewer_dir + "/node_modules/three/build/three.module.js"))
    std::cerr << "earshot: warning: three.js is missing in " << o.viewer_dir
              << "/node_modules (run scripts/setup.sh); the viewer page will not render\n";
  std::cerr << "earshot: viewer at http://" << bind << ":" << server->port() << "/ (streams: /frames, /events)"
            << std::endl;
  return server;
}

void feed_server(run_options& opt, net_server& server, bool sector_maps) {
  // The page's compact stream is capped at 50 events/s of wall time: every frame of a paced (--realtime or
  // live) run at 20 frames/s, a sample of a file processed faster than real time, so the viewer stream costs
  // the pipeline thread almost nothing. /frames gets every frame.
  struct event_pacing {
    std::chrono::steady_clock::time_point last{};
    std::int64_t skipped = 0;
  };
  auto pacing = std::make_shared<event_pacing>();
  auto previous = std::move(opt.on_frame);
  opt.on_frame = [&server, sector_maps, previous, pacing](const frame_result& r, const pipeline& p) {
    if (previous) previous(r, p);
    const std::string line = frame_json(r, sector_maps ? &p.sectors() : nullptr)
                                 .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    std::string event;
    if (server.has_event_clients()) {
      const auto now = std::chrono::steady_clock::now();
      if (now - pacing->last >= std::chrono::milliseconds(20)) {
        pacing->last = now;
        event = viewer_event_json(r, p);
      } else {
        ++pacing->skipped;
      }
    }
    server.publish(line, event);
  };
  opt.on_stats = [&server, pacing](nlohmann::json& stats) {
    stats["net_events_skipped"] = pacing->skipped;
    server.close();
    const nlohmann::json st = server.stats();
    stats["net_dropped_frames"] = st["net_dropped_frames"];
    stats["net_clients_served"] = st["clients_served"];
    stats["net_clients"] = st["clients"];
  };
}

}  // namespace earshot::cli
