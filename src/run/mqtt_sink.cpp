// SPDX-License-Identifier: MIT
#include "earshot/run/mqtt_sink.hpp"

#include <mosquitto.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "earshot/core/error.hpp"
#include "earshot/io/json_lines.hpp"

namespace earshot {

namespace {

constexpr int keepalive_s = 10;
// Reconnection back-off: 1 s, 2 s, 4 s, then every 8 s.
constexpr unsigned reconnect_delay_s = 1, reconnect_delay_max_s = 8;

[[noreturn]] void bad_url(const std::string& url, const std::string& why) {
  throw input_error(diagnostic{"", 0, 0, "--mqtt", url, why + "; expected mqtt://host[:port] or mqtts://host[:port]"});
}

void library_init() {
  static const int once = mosquitto_lib_init();  // not thread-safe itself; a function-local static is
  (void)once;
}

std::string error_text(int rc) { return rc == MOSQ_ERR_ERRNO ? std::strerror(errno) : mosquitto_strerror(rc); }

}  // namespace

mqtt_url parse_mqtt_url(const std::string& url) {
  mqtt_url u;
  u.text = url;
  std::string rest;
  if (url.rfind("mqtt://", 0) == 0) {
    rest = url.substr(7);
  } else if (url.rfind("mqtts://", 0) == 0) {
    rest = url.substr(8);
    u.tls = true;
    u.port = 8883;
  } else {
    bad_url(url, "not an MQTT URL");
  }
  if (!rest.empty() && rest.back() == '/') rest.pop_back();
  if (rest.find('@') != std::string::npos) bad_url(url, "user names and passwords in the URL are not supported");
  if (rest.find('/') != std::string::npos) bad_url(url, "a path is not expected (the topic prefix is --mqtt-prefix)");
  std::string port;
  if (!rest.empty() && rest.front() == '[') {  // [IPv6]
    const std::size_t close = rest.find(']');
    if (close == std::string::npos) bad_url(url, "unclosed '['");
    u.host = rest.substr(1, close - 1);
    if (close + 1 < rest.size()) {
      if (rest[close + 1] != ':') bad_url(url, "unexpected text after ']'");
      port = rest.substr(close + 2);
      if (port.empty()) bad_url(url, "empty port");
    }
  } else {
    const std::size_t colon = rest.find(':');
    u.host = rest.substr(0, colon);
    if (colon != std::string::npos) {
      port = rest.substr(colon + 1);
      if (port.empty()) bad_url(url, "empty port");
    }
    for (char c : u.host)
      if (std::isalnum(static_cast<unsigned char>(c)) == 0 && c != '.' && c != '-' && c != '_')
        bad_url(url, "not a host name");
  }
  if (u.host.empty()) bad_url(url, "no host");
  if (!port.empty()) {
    if (port.size() > 5 || !std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; }))
      bad_url(url, "the port is not a number");
    u.port = std::stoi(port);
    if (u.port < 1 || u.port > 65535) bad_url(url, "the port is not in [1, 65535]");
  }
  return u;
}

void mqtt_open(mosquitto*& mosq, const mqtt_url& url, const std::string& client_id, const std::string& cafile,
               void* user, const std::function<void(mosquitto*)>& set_callbacks) {
  library_init();
  mosq = mosquitto_new(client_id.c_str(), true, user);
  if (mosq == nullptr) throw runtime_failure("cannot create an MQTT client for " + url.text);
  auto fail = [&](const std::string& why) {
    mosquitto_loop_stop(mosq, true);
    mosquitto_destroy(mosq);
    mosq = nullptr;
    throw runtime_failure("cannot connect to the MQTT broker at " + url.text + ": " + why);
  };
  set_callbacks(mosq);
  mosquitto_reconnect_delay_set(mosq, reconnect_delay_s, reconnect_delay_max_s, true);
  mosquitto_int_option(mosq, MOSQ_OPT_TCP_NODELAY, 1);
  if (url.tls) {
    const int rc = cafile.empty() ? mosquitto_int_option(mosq, MOSQ_OPT_TLS_USE_OS_CERTS, 1)
                                  : mosquitto_tls_set(mosq, cafile.c_str(), nullptr, nullptr, nullptr, nullptr);
    if (rc != MOSQ_ERR_SUCCESS) fail("TLS setup (CA file '" + cafile + "'): " + error_text(rc));
  }
  // The TCP (and TLS) connection synchronously, then the broker's answer (CONNACK) on the network thread.
  const int rc = mosquitto_connect(mosq, url.host.c_str(), url.port, keepalive_s);
  if (rc != MOSQ_ERR_SUCCESS) fail(error_text(rc));
  if (mosquitto_loop_start(mosq) != MOSQ_ERR_SUCCESS) fail("cannot start the network thread");
}

mqtt_client::mqtt_client(const mqtt_url& url, const std::string& config_text, const std::string& array_name,
                         const mqtt_options& opt)
    : url_(url),
      opt_(opt),
      prefix_(opt.prefix.empty() ? "earshot/" + array_name : opt.prefix),
      config_text_(config_text) {
  if (prefix_.empty() || prefix_.find_first_of("+#") != std::string::npos || prefix_.back() == '/')
    throw input_error(diagnostic{"", 0, 0, "--mqtt-prefix", prefix_,
                                 "a topic prefix must be non-empty, without the wildcards + and #, and not end in /"});
  const std::string id = "earshot-" + array_name + "-" + std::to_string(::getpid());
  mqtt_open(mosq_, url_, id, opt_.cafile, this, [](mosquitto* m) {
    mosquitto_connect_callback_set(m, &mqtt_client::connect_cb);
    mosquitto_disconnect_callback_set(m, &mqtt_client::disconnect_cb);
    mosquitto_publish_callback_set(m, &mqtt_client::publish_cb);
  });
  auto fail = [this](const std::string& why) {
    mosquitto_loop_stop(mosq_, true);
    mosquitto_destroy(mosq_);
    mosq_ = nullptr;
    throw runtime_failure("cannot connect to the MQTT broker at " + url_.text + ": " + why);
  };
  {
    std::unique_lock lock(mutex_);
    changed_.wait_for(lock, std::chrono::duration<double>(opt_.connect_timeout_s), [this] { return connack_rc_ >= 0; });
    if (connack_rc_ < 0) {
      lock.unlock();
      fail("no answer within " + std::to_string(static_cast<int>(opt_.connect_timeout_s)) + " s");
    }
    if (connack_rc_ != 0) {
      const int refused = connack_rc_;
      lock.unlock();
      fail(std::string("refused: ") + mosquitto_connack_string(refused));
    }
  }
}

mqtt_client::~mqtt_client() {
  if (mosq_ == nullptr) return;
  {
    // The last lines (stats, end: QoS 1) acknowledged, unless the broker is stalled. A broker that went away
    // and is being reconnected to gets the same close_timeout_s to come back and take them (the network
    // thread resends them on reconnection); one that is gone costs the run that time at its end, no more.
    std::unique_lock lock(mutex_);
    changed_.wait_for(lock, std::chrono::duration<double>(opt_.close_timeout_s),
                      [this] { return pending_.empty() || stalled_; });
    closing_ = true;
  }
  mosquitto_disconnect(mosq_);
  bool clean = false;
  {
    std::unique_lock lock(mutex_);
    clean = !stalled_ && changed_.wait_for(lock, std::chrono::seconds(1), [this] { return !connected_; });
  }
  // A broker that stopped reading may never take the DISCONNECT: then the network thread is cancelled.
  mosquitto_loop_stop(mosq_, !clean);
  mosquitto_destroy(mosq_);
}

void mqtt_client::connect_cb(mosquitto*, void* self, int rc) { static_cast<mqtt_client*>(self)->on_connect(rc); }
void mqtt_client::disconnect_cb(mosquitto*, void* self, int rc) { static_cast<mqtt_client*>(self)->on_disconnect(rc); }
void mqtt_client::publish_cb(mosquitto*, void* self, int mid) { static_cast<mqtt_client*>(self)->on_publish(mid); }

void mqtt_client::on_connect(int rc) {
  {
    std::lock_guard lock(mutex_);
    connack_rc_ = rc;
    if (rc != 0) {
      changed_.notify_all();
      return;
    }
    connected_ = true;
    // libmosquitto discards the QoS 0 messages it had not written when the connection went: those frames are lost.
    for (auto it = pending_.begin(); it != pending_.end();) {
      if (it->second == kind::acked) {
        ++it;
        continue;
      }
      if (it->second == kind::frame) ++counts_.lost;
      it = pending_.erase(it);
    }
    if (ever_connected_) ++counts_.reconnections;
    if (lost_reported_) std::fprintf(stderr, "earshot: MQTT: connected to %s again\n", url_.text.c_str());
    ever_connected_ = true;
    lost_reported_ = false;
    changed_.notify_all();
  }
  publish_config();  // again after a reconnection: a restarted broker may have lost the retained message
}

void mqtt_client::on_disconnect(int rc) {
  std::lock_guard lock(mutex_);
  connected_ = false;
  if (rc != 0 && !closing_ && ever_connected_ && !lost_reported_) {
    std::fprintf(stderr,
                 "earshot: MQTT: lost the connection to %s (%s); reconnecting, frames are counted as dropped "
                 "meanwhile\n",
                 url_.text.c_str(), mosquitto_strerror(rc));
    lost_reported_ = true;
  }
  changed_.notify_all();
}

void mqtt_client::on_publish(int mid) {
  std::lock_guard lock(mutex_);
  const auto it = pending_.find(mid);
  if (it == pending_.end()) {
    early_.insert(mid);
    if (early_.size() > 4096) early_.clear();  // ids of messages already counted as lost, arriving late
    return;
  }
  if (it->second == kind::frame) ++counts_.published;
  pending_.erase(it);
  if (stalled_ && pending_.size() <= opt_.max_pending_messages / 2) {
    stalled_ = false;
    std::fprintf(stderr, "earshot: MQTT: the broker at %s takes messages again\n", url_.text.c_str());
  }
  changed_.notify_all();
}

bool mqtt_client::publish(const std::string& topic, const std::string& payload, int qos, bool retain, kind k) {
  int mid = 0;
  const int rc =
      mosquitto_publish(mosq_, &mid, topic.c_str(), static_cast<int>(payload.size()), payload.data(), qos, retain);
  std::lock_guard lock(mutex_);
  if (rc != MOSQ_ERR_SUCCESS) {
    if (k == kind::frame) ++counts_.lost;
    return false;
  }
  if (early_.erase(mid) != 0) {  // already on the socket
    if (k == kind::frame) ++counts_.published;
  } else {
    pending_[mid] = k;
  }
  return true;
}

void mqtt_client::publish_config() { publish(prefix_ + "/config", config_text_, 1, true, kind::acked); }

void mqtt_client::consume(const queued_line& l) {
  if (l.type != "frame") {  // stats and end lines: QoS 1, never held back by the frames' bound
    bool connected = false;
    {
      std::lock_guard lock(mutex_);
      connected = connected_;
    }
    if (connected) publish(prefix_ + "/" + l.type, l.line, 1, false, kind::acked);
    return;
  }
  {
    std::unique_lock lock(mutex_);
    ++counts_.frames_consumed;
    if (!connected_) {
      ++counts_.lost;
      return;
    }
    if (pending_.size() >= opt_.max_pending_messages) {
      // The socket takes nothing: wait a little once, then count the broker as stalled and drop without waiting
      // until it drains again (so that the queue in front never backs up behind a stalled broker).
      if (!stalled_)
        changed_.wait_for(lock, std::chrono::duration<double>(opt_.stall_wait_s),
                          [this] { return pending_.size() < opt_.max_pending_messages || !connected_; });
      if (!connected_ || pending_.size() >= opt_.max_pending_messages) {
        if (!stalled_ && connected_)
          std::fprintf(stderr,
                       "earshot: MQTT: the broker at %s takes no more messages; frames are counted as dropped "
                       "until it does\n",
                       url_.text.c_str());
        stalled_ = connected_;
        ++counts_.lost;
        return;
      }
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  if (publish(prefix_ + "/frame", l.line, 0, false, kind::frame)) {
    nlohmann::json tracks = {{"type", "tracks"},
                             {"t", l.json.value("t", nlohmann::json())},
                             {"frame", l.json.value("frame", nlohmann::json())},
                             {"tracks", l.json.value("tracks", nlohmann::json::array())}};
    publish(prefix_ + "/tracks", json_line_text(tracks), 0, false, kind::part);
    if (const auto maps = l.json.find("sector_maps"); maps != l.json.end()) {
      nlohmann::json m = {{"type", "sector_maps"},
                          {"t", l.json.value("t", nlohmann::json())},
                          {"frame", l.json.value("frame", nlohmann::json())},
                          {"sector_maps", *maps}};
      publish(prefix_ + "/sector_maps", json_line_text(m), 0, false, kind::part);
    }
  }
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::lock_guard lock(mutex_);
  counts_.publish_s += dt;
}

void mqtt_client::settle(double timeout_s) {
  std::unique_lock lock(mutex_);
  auto no_frames = [this] {
    return std::none_of(pending_.begin(), pending_.end(), [](const auto& p) { return p.second == kind::frame; });
  };
  changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return stalled_ || no_frames(); });
  for (auto it = pending_.begin(); it != pending_.end();) {
    if (it->second != kind::frame) {
      ++it;
      continue;
    }
    ++counts_.lost;
    it = pending_.erase(it);
  }
}

mqtt_client::counts mqtt_client::snapshot() const {
  std::lock_guard lock(mutex_);
  counts c = counts_;
  c.connected = connected_;
  return c;
}

mqtt_sink::mqtt_sink(const mqtt_url& url, const settings& s, const mqtt_options& opt)
    : client_(url, to_config_text(s), s.array_name, opt), queue_("mqtt", client_) {}

void mqtt_sink::frame(const frame_record& r) {
  const auto t0 = std::chrono::steady_clock::now();
  queue_.frame(r);
  enqueue_ += std::chrono::steady_clock::now() - t0;
  ++frames_;
}

void mqtt_sink::counters(nlohmann::json& j) const {
  const mqtt_client::counts c = client_.snapshot();
  const auto ms_per_frame = [](double s, std::int64_t n) { return n > 0 ? round_to(1e3 * s / n, 1e-5) : 0.0; };
  // The queue counts what it handed to the client as delivered; of those, the lost ones never left.
  j["mqtt_delivered_frames"] = c.published;
  j["mqtt_dropped_frames"] = queue_.dropped_frames() + c.lost;
  j["mqtt_lost_frames"] = c.lost;
  j["mqtt_connected"] = c.connected;
  j["mqtt_reconnections"] = c.reconnections;
  j["mqtt_enqueue_ms_per_frame"] = ms_per_frame(std::chrono::duration<double>(enqueue_).count(), frames_);
  j["mqtt_publish_ms_per_frame"] = ms_per_frame(c.publish_s, static_cast<std::int64_t>(c.published));
}

void mqtt_sink::add_stats(nlohmann::json& stats, bool final) {
  queue_.add_stats(stats, final);  // the final one waits for the queue to drain into the client
  if (final) client_.settle(1.0);
  counters(stats);
}

void mqtt_sink::add_end(nlohmann::json& end) {
  queue_.add_end(end);
  counters(end);
}

}  // namespace earshot
