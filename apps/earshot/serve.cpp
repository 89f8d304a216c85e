// SPDX-License-Identifier: MIT
#include "serve.hpp"

#include <pthread.h>

#include <csignal>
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

std::unique_ptr<net_server> start_server(const pipeline& pipe, const std::string& bind, int port) {
  net_server_options o;
  o.bind_address = bind;
  o.port = port;
  o.viewer_dir = viewer_dir();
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
      server = std::make_unique<net_server>(o, viewer_config_json(pipe.config(), pipe.grid(), pipe.sectors()));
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

}  // namespace earshot::cli
