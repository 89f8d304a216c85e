// SPDX-License-Identifier: MIT
// The subscribing MQTT client of `earshot fuse` (run/mqtt_subscriber.hpp).
#include "earshot/run/mqtt_subscriber.hpp"

#include <mosquitto.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "earshot/core/error.hpp"

namespace earshot {

mqtt_subscriber::mqtt_subscriber(const mqtt_url& url, const std::string& client_name,
                                 std::vector<std::pair<std::string, int>> topics, handler on_message,
                                 const std::string& cafile, double connect_timeout_s)
    : url_(url), topics_(std::move(topics)), on_message_(std::move(on_message)) {
  const std::string id = "earshot-" + client_name + "-" + std::to_string(::getpid());
  mqtt_open(mosq_, url_, id, cafile, this, [](mosquitto* m) {
    mosquitto_connect_callback_set(m, &mqtt_subscriber::connect_cb);
    mosquitto_disconnect_callback_set(m, &mqtt_subscriber::disconnect_cb);
    mosquitto_message_callback_set(m, &mqtt_subscriber::message_cb);
    mosquitto_publish_callback_set(m, &mqtt_subscriber::publish_cb);
  });
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, std::chrono::duration<double>(connect_timeout_s), [this] { return connack_rc_ >= 0; });
  const int rc = connack_rc_;
  if (rc == 0) return;
  lock.unlock();
  mosquitto_loop_stop(mosq_, true);
  mosquitto_destroy(mosq_);
  mosq_ = nullptr;
  throw runtime_failure("cannot connect to the MQTT broker at " + url_.text + ": " +
                        (rc < 0 ? "no answer within " + std::to_string(static_cast<int>(connect_timeout_s)) + " s"
                                : std::string("refused: ") + mosquitto_connack_string(rc)));
}

mqtt_subscriber::~mqtt_subscriber() {
  if (mosq_ == nullptr) return;
  {
    std::lock_guard lock(mutex_);
    closing_ = true;
  }
  mosquitto_disconnect(mosq_);
  bool clean = false;
  {
    std::unique_lock lock(mutex_);
    clean = changed_.wait_for(lock, std::chrono::seconds(1), [this] { return !connected_; });
  }
  mosquitto_loop_stop(mosq_, !clean);
  mosquitto_destroy(mosq_);
}

void mqtt_subscriber::connect_cb(mosquitto* m, void* self, int rc) {
  auto* s = static_cast<mqtt_subscriber*>(self);
  {
    std::lock_guard lock(s->mutex_);
    s->connack_rc_ = rc;
    if (rc == 0) {
      s->connected_ = true;
      if (s->ever_connected_) ++s->reconnections_;
      if (s->lost_reported_) std::fprintf(stderr, "earshot fuse: MQTT: connected to %s again\n", s->url_.text.c_str());
      s->ever_connected_ = true;
      s->lost_reported_ = false;
    }
    s->changed_.notify_all();
  }
  if (rc != 0) return;
  // A clean session: the subscriptions are made again at every connection.
  for (const auto& [topic, qos] : s->topics_) mosquitto_subscribe(m, nullptr, topic.c_str(), qos);
}

void mqtt_subscriber::disconnect_cb(mosquitto*, void* self, int rc) {
  auto* s = static_cast<mqtt_subscriber*>(self);
  std::lock_guard lock(s->mutex_);
  s->connected_ = false;
  s->unacked_.clear();
  if (rc != 0 && !s->closing_ && !s->lost_reported_) {
    std::fprintf(stderr, "earshot fuse: MQTT: lost the connection to %s (%s); reconnecting\n", s->url_.text.c_str(),
                 mosquitto_strerror(rc));
    s->lost_reported_ = true;
  }
  s->changed_.notify_all();
}

void mqtt_subscriber::message_cb(mosquitto*, void* self, const mosquitto_message* m) {
  auto* s = static_cast<mqtt_subscriber*>(self);
  if (m == nullptr || m->topic == nullptr) return;
  std::string payload;
  if (m->payloadlen > 0) payload.assign(static_cast<const char*>(m->payload), static_cast<std::size_t>(m->payloadlen));
  s->on_message_(m->topic, std::move(payload));
}

void mqtt_subscriber::publish_cb(mosquitto*, void* self, int mid) {
  auto* s = static_cast<mqtt_subscriber*>(self);
  std::lock_guard lock(s->mutex_);
  if (s->unacked_.erase(mid) == 0) {
    s->early_.insert(mid);  // before publish() recorded it (or a QoS 0 message: forgotten below)
    if (s->early_.size() > 4096) s->early_.clear();
  }
  s->changed_.notify_all();
}

bool mqtt_subscriber::publish(const std::string& topic, const std::string& payload, int qos, bool retain) {
  {
    std::lock_guard lock(mutex_);
    if (!connected_) return false;
  }
  int mid = 0;
  const int rc =
      mosquitto_publish(mosq_, &mid, topic.c_str(), static_cast<int>(payload.size()), payload.data(), qos, retain);
  if (rc != MOSQ_ERR_SUCCESS) return false;
  std::lock_guard lock(mutex_);
  if (early_.erase(mid) == 0 && qos > 0) unacked_.insert(mid);
  return true;
}

void mqtt_subscriber::flush(double timeout_s) {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [this] { return unacked_.empty() || !connected_; });
}

bool mqtt_subscriber::connected() const {
  std::lock_guard lock(mutex_);
  return connected_;
}

std::uint64_t mqtt_subscriber::reconnections() const {
  std::lock_guard lock(mutex_);
  return reconnections_;
}

}  // namespace earshot

namespace {

std::unique_ptr<earshot::frame_sink> make_mqtt_sink(const earshot::mqtt_url& url, const earshot::settings& s,
                                                    const earshot::mqtt_options& opt) {
  return std::make_unique<earshot::mqtt_sink>(url, s, opt);
}

std::unique_ptr<earshot::message_client> make_subscriber(const earshot::mqtt_url& url, const std::string& client_name,
                                                         std::vector<std::pair<std::string, int>> topics,
                                                         earshot::mqtt_subscriber::handler on_message,
                                                         const std::string& cafile) {
  return std::make_unique<earshot::mqtt_subscriber>(url, client_name, std::move(topics), std::move(on_message), cafile);
}

}  // namespace

extern "C" const earshot::mqtt_module earshot_mqtt_module = {earshot::parse_mqtt_url, make_mqtt_sink, make_subscriber};
