// SPDX-License-Identifier: MIT
// An MQTT client that subscribes and publishes, for `earshot fuse` (docs/fuse.md): connects as the MQTT output
// does (mqtt_open: the same URL forms, TLS, back-off), subscribes to its topics again after every reconnection,
// and hands every message to a callback on libmosquitto's network thread. Losing and regaining the broker is said
// once each on stderr. Not real-time code.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

#include "earshot/run/mqtt_sink.hpp"

struct mosquitto;
struct mosquitto_message;

namespace earshot {

/// What `earshot fuse` calls on its client. The program holds it by this interface: the client's code is in the
/// MQTT module (docs/architecture.md "Modules"), and this class, having no key function, has its vtable and
/// typeinfo wherever it is used (the sanitizer build's vptr checks need them in the program).
class message_client {
 public:
  virtual ~message_client() = default;
  /// Hands a message to libmosquitto; false when not connected or refused (nothing is queued then).
  virtual bool publish(const std::string& topic, const std::string& payload, int qos, bool retain) = 0;
  /// Waits up to timeout_s until the QoS 1 messages published are acknowledged.
  virtual void flush(double timeout_s) = 0;
  virtual bool connected() const = 0;
  virtual std::uint64_t reconnections() const = 0;
};

class mqtt_subscriber final : public message_client {
 public:
  using handler = std::function<void(const std::string& topic, std::string payload)>;

  /// Connects (synchronously, up to connect_timeout_s for the broker's answer) and subscribes to `topics`
  /// (topic, QoS). Throws runtime_failure naming the URL when the broker cannot be reached or refuses.
  mqtt_subscriber(const mqtt_url& url, const std::string& client_name, std::vector<std::pair<std::string, int>> topics,
                  handler on_message, const std::string& cafile = "", double connect_timeout_s = 5.0);
  ~mqtt_subscriber() override;
  mqtt_subscriber(const mqtt_subscriber&) = delete;
  mqtt_subscriber& operator=(const mqtt_subscriber&) = delete;

  bool publish(const std::string& topic, const std::string& payload, int qos, bool retain) override;
  void flush(double timeout_s) override;
  bool connected() const override;
  std::uint64_t reconnections() const override;

 private:
  static void connect_cb(mosquitto*, void* self, int rc);
  static void disconnect_cb(mosquitto*, void* self, int rc);
  static void message_cb(mosquitto*, void* self, const mosquitto_message* m);
  static void publish_cb(mosquitto*, void* self, int mid);

  mqtt_url url_;
  std::vector<std::pair<std::string, int>> topics_;
  handler on_message_;
  mosquitto* mosq_ = nullptr;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  int connack_rc_ = -1;
  bool connected_ = false, ever_connected_ = false, lost_reported_ = false, closing_ = false;
  std::uint64_t reconnections_ = 0;
  std::unordered_set<int> unacked_, early_;  ///< QoS 1 message ids not yet acknowledged; callbacks seen first
};

/// The MQTT module's table (libearshot_mqtt.so, which the program loads only for `run --mqtt` and `fuse --mqtt`:
/// docs/architecture.md "Modules"). Each entry throws as the function or constructor it stands for.
struct mqtt_module {
  mqtt_url (*parse_url)(const std::string& url);
  std::unique_ptr<frame_sink> (*make_sink)(const mqtt_url& url, const settings& s, const mqtt_options& opt);
  std::unique_ptr<message_client> (*make_subscriber)(const mqtt_url& url, const std::string& client_name,
                                                     std::vector<std::pair<std::string, int>> topics,
                                                     mqtt_subscriber::handler on_message, const std::string& cafile);
};

}  // namespace earshot

extern "C" {
extern const earshot::mqtt_module earshot_mqtt_module;
}
