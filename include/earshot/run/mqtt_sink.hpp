// SPDX-License-Identifier: MIT
// MQTT output (docs/mqtt.md): every output line of a run, the same JSON text, published to a broker under a
// topic prefix (default earshot/<array.name>): <prefix>/frame, <prefix>/tracks (the frame's tracks with its t and
// frame number), <prefix>/sector_maps (with --sector-maps), <prefix>/stats, <prefix>/end, and the effective config
// (to_config_text) retained at <prefix>/config. Client: libmosquitto's C API with its own network thread, which
// reconnects with back-off. The mqtt_client is a line_consumer behind a queued_sink named "mqtt" (the processing
// thread only copies each line into that queue); mqtt_sink bundles the two as one frame_sink. Frames the client
// cannot send (no connection, or the broker stopped taking messages) are counted as lost, and the stats and end
// lines' mqtt_dropped_frames include them, so mqtt_delivered_frames + mqtt_dropped_frames = frames at the end.
// Not real-time code.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <unordered_map>
#include <unordered_set>

#include "earshot/run/queued_sink.hpp"

struct mosquitto;

namespace earshot {

/// A broker address: mqtt://host[:port] (default 1883) or mqtts://host[:port] (TLS, default 8883).
struct mqtt_url {
  std::string text;  ///< as given
  std::string host;
  int port = 1883;
  bool tls = false;
};

/// Throws input_error when `url` is not mqtt://host[:port] or mqtts://host[:port].
mqtt_url parse_mqtt_url(const std::string& url);

/// Makes `mosq` a libmosquitto client for `url` with earshot's settings (clean session, reconnection back-off 1,
/// 2, 4, then every 8 s, TCP_NODELAY, TLS with `cafile` or the system's CAs), its callbacks installed by
/// `set_callbacks` (with `user` as their user data), then opens the TCP connection and starts the network thread
/// (so `mosq` is set before any callback can run); the broker's answer comes later to the connect callback.
/// Shared by the MQTT output and `earshot fuse`'s client. Throws runtime_failure naming the URL (`mosq` is then
/// null and nothing is left behind).
void mqtt_open(mosquitto*& mosq, const mqtt_url& url, const std::string& client_id, const std::string& cafile,
               void* user, const std::function<void(mosquitto*)>& set_callbacks);

struct mqtt_options {
  std::string prefix;                     ///< topic prefix; empty: earshot/<array.name>
  std::string cafile;                     ///< mqtts: the CA certificates (PEM); empty: the system's
  double connect_timeout_s = 5.0;         ///< at start: the broker must accept the connection within this time
  std::size_t max_pending_messages = 96;  ///< handed to libmosquitto but not yet on the socket
  double stall_wait_s = 0.25;             ///< how long a frame waits for room before the broker counts as stalled
  double close_timeout_s = 2.0;           ///< at the end: how long to wait for the broker to acknowledge the last lines
};

class mqtt_client final : public line_consumer {
 public:
  /// Connects (synchronously, once) and publishes the retained config. Throws runtime_failure naming the URL
  /// when the broker cannot be reached or refuses the connection.
  mqtt_client(const mqtt_url& url, const std::string& config_text, const std::string& array_name,
              const mqtt_options& opt);
  ~mqtt_client() override;
  mqtt_client(const mqtt_client&) = delete;
  mqtt_client& operator=(const mqtt_client&) = delete;

  void consume(const queued_line& l) override;
  /// Waits up to `timeout_s` for the frames handed to libmosquitto to reach the socket; those that do not are
  /// counted as lost (so that the final counts add up).
  void settle(double timeout_s);
  const std::string& prefix() const noexcept { return prefix_; }

  struct counts {
    std::uint64_t published = 0, lost = 0, reconnections = 0, frames_consumed = 0;
    double publish_s = 0;  ///< wall time handing frames' messages to libmosquitto, on the MQTT thread
    bool connected = false;
  };
  counts snapshot() const;

 private:
  enum class kind { frame, part, acked };  ///< a frame line, its tracks or sector maps (QoS 0), QoS 1 lines
  bool publish(const std::string& topic, const std::string& payload, int qos, bool retain, kind k);
  void publish_config();
  void on_connect(int rc);
  void on_disconnect(int rc);
  void on_publish(int mid);
  static void connect_cb(mosquitto*, void* self, int rc);
  static void disconnect_cb(mosquitto*, void* self, int rc);
  static void publish_cb(mosquitto*, void* self, int mid);

  mqtt_url url_;
  mqtt_options opt_;
  std::string prefix_, config_text_;
  mosquitto* mosq_ = nullptr;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::unordered_map<int, kind> pending_;  ///< message id -> what it carries, until on the socket (QoS 0) or acked
  std::unordered_set<int> early_;          ///< ids whose on_publish came before mosquitto_publish returned
  bool connected_ = false, ever_connected_ = false, lost_reported_ = false, stalled_ = false, closing_ = false;
  int connack_rc_ = -1;
  counts counts_;
};

/// The MQTT output as one sink: a queued_sink named "mqtt" in front of an mqtt_client.
class mqtt_sink final : public frame_sink {
 public:
  mqtt_sink(const mqtt_url& url, const settings& s, const mqtt_options& opt);
  void frame(const frame_record& r) override;
  void add_stats(nlohmann::json& stats, bool final) override;
  void add_end(nlohmann::json& end) override;
  void line(const output_line& l) override { queue_.line(l); }
  const std::string& prefix() const noexcept { return client_.prefix(); }

 private:
  void counters(nlohmann::json& j) const;

  mqtt_client client_;
  queued_sink queue_;  ///< after client_: destroyed first, so the queue drains into a live client
  std::int64_t frames_ = 0;
  std::chrono::steady_clock::duration enqueue_{};
};

}  // namespace earshot
