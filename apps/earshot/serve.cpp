// SPDX-License-Identifier: MIT
#include "serve.hpp"

#include <pthread.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <ctime>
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

std::unique_ptr<net_server> start_server(const settings& s, const std::string& bind, int port) {
  net_server_options o;
  o.bind_address = bind;
  o.port = port;
  o.viewer_dir = viewer_dir();
  const sphere_grid grid(s.radii_m, s.recursion_depth);
  const sector_mapper sectors(s, grid);
  std::unique_ptr<net_server> server;
  {
    // The server's thread inherits this mask: SIGINT/SIGTERM then always reach the processing thread (whose
    // handler sets the stop flag), as in JACK's threads (docs/jack.md), and never interrupt the server's poll().
    sigset_t stop_signals, old;
    sigemptyset(&stop_signals);
    sigaddset(&stop_signals, SIGINT);
    sigaddset(&stop_signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &stop_signals, &old);
    try {
      server = std::make_unique<net_server>(o, viewer_config_json(s, grid, sectors));
    } catch (...) {
      pthread_sigmask(SIG_SETMASK, &old, nullptr);
      throw;
    }
    pthread_sigmask(SIG_SETMASK, &old, nullptr);
  }
  if (!std::filesystem::exists(o.viewer_dir + "/node_modules/three/build/three.module.js"))
    std::cerr << "earshot: warning: three.js is missing in " << o.viewer_dir
              << "/node_modules (run scripts/setup.sh); the viewer page will not render\n";
  std::cerr << "earshot: viewer at http://" << bind << ":" << server->port() << "/ (streams: /frames, /events)"
            << std::endl;
  return server;
}

server_feed make_server_feed(net_server& server, bool sector_maps) {
  // The page's compact stream is capped at 50 events/s of wall time (a token bucket with bursts of 10, so a
  // paced run that fell behind and catches up in a burst still sends every frame): every frame of a paced
  // (--realtime or live) run at 20 frames/s, a sample of a file processed faster than real time, so the viewer
  // stream costs the pipeline thread almost nothing. /frames gets every frame.
  //
  // What clients cost the pipeline thread is measured on that thread (the stats line, docs/output.md): its CPU
  // time per frame from the first frame on (CLOCK_THREAD_CPUTIME_ID: other threads and other processes do not
  // count), and the wall and CPU time of this hook (building the lines and queueing them), with the voluntary
  // context switches inside it: each is a wait (a contended lock, a blocking call), so a pipeline that waited
  // for a client would show them.
  struct event_pacing {
    std::chrono::steady_clock::time_point last{};
    double tokens = 10;  // the cap is a token bucket: 50 per second, bursts of up to 10
    std::int64_t skipped = 0;
    std::int64_t frames = 0, first_cpu_ns = 0, last_cpu_ns = 0, hook_wall_ns = 0, hook_cpu_ns = 0, hook_max_ns = 0;
    long hook_waits = 0;
  };
  auto pacing = std::make_shared<event_pacing>();
  server_feed feed;
  feed.on_frame = [&server, sector_maps, pacing](const frame_result& r, const pipeline& p) {
    const std::int64_t cpu0 = thread_cpu_ns();
    const long waits0 = voluntary_switches();
    const auto wall0 = std::chrono::steady_clock::now();
    if (pacing->frames == 0) pacing->first_cpu_ns = cpu0;
    if (!server.has_stream_clients()) {  // nobody follows a stream: nothing to build
      pacing->last_cpu_ns = thread_cpu_ns();
      pacing->hook_cpu_ns += pacing->last_cpu_ns - cpu0;
      pacing->hook_wall_ns +=
          std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - wall0).count();
      ++pacing->frames;
      return;
    }
    const std::string line = frame_json(r, sector_maps ? &p.sectors() : nullptr)
                                 .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    std::string event;
    if (server.has_event_clients()) {
      const auto now = std::chrono::steady_clock::now();
      if (pacing->last != std::chrono::steady_clock::time_point{})
        pacing->tokens = std::min(10.0, pacing->tokens + 50.0 * std::chrono::duration<double>(now - pacing->last).count());
      pacing->last = now;
      if (pacing->tokens >= 1.0) {
        pacing->tokens -= 1.0;
        event = viewer_event_json(r, p);
      } else {
        ++pacing->skipped;
      }
    }
    server.publish(line, event);
    const std::int64_t wall_ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - wall0).count();
    const std::int64_t cpu1 = thread_cpu_ns();
    pacing->hook_waits += voluntary_switches() - waits0;
    pacing->hook_wall_ns += wall_ns;
    pacing->hook_max_ns = std::max(pacing->hook_max_ns, wall_ns);
    pacing->hook_cpu_ns += cpu1 - cpu0;
    pacing->last_cpu_ns = cpu1;
    ++pacing->frames;
  };
  feed.on_stats = [&server, pacing](nlohmann::json& stats, bool final) {
    stats["net_events_skipped"] = pacing->skipped;
    const auto ms = [](std::int64_t ns, std::int64_t n) { return n > 0 ? round_to(1e-6 * ns / n, 1e-5) : 0.0; };
    const event_pacing& m = *pacing;
    stats["pipeline_thread_cpu_ms_per_frame"] = ms(m.last_cpu_ns - m.first_cpu_ns, m.frames - 1);
    stats["net_publish_ms_per_frame"] = ms(m.hook_wall_ns, m.frames);
    stats["net_publish_cpu_ms_per_frame"] = ms(m.hook_cpu_ns, m.frames);
    stats["net_publish_max_ms"] = ms(m.hook_max_ns, 1);
    stats["net_publish_waits"] = m.hook_waits;
    // The last line: the streams end first (clients get what is queued, for up to the drain timeout), so the
    // counts below are final. Before that (a live run's periodic lines) they are the counts so far.
    if (final) server.close();
    const nlohmann::json st = server.stats();
    stats["net_dropped_frames"] = st["net_dropped_frames"];
    stats["net_clients_served"] = st["clients_served"];
    stats["net_clients"] = st["clients"];
  };
  return feed;
}

void feed_server(run_options& opt, net_server& server, bool sector_maps) {
  server_feed feed = make_server_feed(server, sector_maps);
  auto previous = std::move(opt.on_frame);
  opt.on_frame = [previous, serve = std::move(feed.on_frame)](const frame_result& r, const pipeline& p) {
    if (previous) previous(r, p);
    serve(r, p);
  };
  opt.on_stats = [serve = std::move(feed.on_stats)](nlohmann::json& stats) { serve(stats, true); };
}

}  // namespace earshot::cli
