// SPDX-License-Identifier: MIT
// The HTTP server of `earshot run --serve` (docs/contracts.md "Network"): GET / the viewer page (and its files),
// GET /frames the frame lines as chunked application/x-ndjson, GET /events the viewer's compact stream
// (Server-Sent Events: energies quantised to 8 bits, base64), GET /config the effective configuration and grid,
// GET /health. One thread of its own, poll() over non-blocking sockets. publish() never waits for a client: each
// streaming client has a bounded queue; when it is full the oldest frame is dropped and counted for that client.
// Not real-time code (publish() takes a short mutex and allocates), but it never blocks on the network.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "earshot/pipeline/pipeline.hpp"

namespace earshot {

struct net_server_options {
  std::string bind_address = "127.0.0.1";
  int port = 0;                    ///< 0: any free port (see net_server::port())
  std::string viewer_dir;          ///< directory with index.html, *.js and node_modules/three
  std::size_t queue_frames = 64;   ///< per-client queue bound (frames); the oldest is dropped beyond it
  double drain_timeout_s = 2.0;    ///< at close(), how long clients get to receive what is queued
  double request_timeout_s = 5.0;  ///< a request head not complete by then gets 408 and is closed
  double reply_timeout_s = 30.0;   ///< a reply (page, /config) the client does not read by then is dropped
};

class net_server {
 public:
  /// Binds and starts serving; throws runtime_failure when the address cannot be bound.
  net_server(const net_server_options& opt, nlohmann::json config);
  ~net_server();
  net_server(const net_server&) = delete;
  net_server& operator=(const net_server&) = delete;

  int port() const noexcept;
  /// Queues one frame for every streaming client: `line` (one JSON object, no newline) for /frames and
  /// `event` (the compact JSON) for /events. Never blocks on a client; does nothing when no client streams.
  void publish(const std::string& line, const std::string& event);
  /// True when some client follows /events (the compact event is only worth building then).
  bool has_event_clients() const noexcept;
  /// True when some client follows /frames or /events (publish() does nothing otherwise).
  bool has_stream_clients() const noexcept;
  /// Ends the streams (after letting clients drain for up to drain_timeout_s) and stops the thread.
  void close();
  /// {"clients_served", "net_dropped_frames", "clients": [{"id","path","frames_sent","dropped_frames"}...]}
  nlohmann::json stats() const;
  std::uint64_t dropped_frames() const;

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

/// The /config object: effective settings (config text), grid points per sphere, radii, microphones (array
/// frame), sector layout.
nlohmann::json viewer_config_json(const settings& s, const sphere_grid& grid, const sector_mapper& sectors);
/// The compact /events object of one frame: its frame line (without sector_maps), the energies of every grid
/// point quantised to 0..255 of the frame's maximum (base64) and the sector maps (0..255, base64), from `p`'s
/// state after that frame.
std::string viewer_event_json(const nlohmann::json& frame_line, const pipeline& p);

}  // namespace earshot
