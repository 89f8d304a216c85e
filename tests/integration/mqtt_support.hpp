// SPDX-License-Identifier: MIT
// Test helpers for the MQTT tests (tests/integration/test_mqtt.cpp, test_fuse.cpp): Debian's mosquitto broker
// started on a free loopback port, mosquitto_sub as a real subscriber, child processes.
#pragma once

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "net_support.hpp"

namespace mqtt_test {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using namespace net_test;

inline const std::string artifacts = fs::path(EARSHOT_BINARY).parent_path().string() + "/test-artifacts/mqtt";
inline const char* const broker_binary = "/usr/sbin/mosquitto";
inline const char* const sub_binary = "/usr/bin/mosquitto_sub";
inline const char* const pub_binary = "/usr/bin/mosquitto_pub";

inline bool have_mqtt() {
#ifdef EARSHOT_HAVE_MQTT
  return fs::exists(broker_binary) && fs::exists(sub_binary) && fs::exists(pub_binary);
#else
  return false;
#endif
}

// A missing broker or client library fails the test: `make test` installs them (scripts/setup.sh full).
#define REQUIRE_MQTT()     \
  ASSERT_TRUE(have_mqtt()) \
      << "no MQTT support in this build, or no mosquitto / mosquitto-clients (scripts/setup.sh full)"

inline pid_t spawn(const std::vector<std::string>& args, const std::string& out, const std::string& err) {
  std::fflush(nullptr);  // or the child repeats what stdout holds
  const pid_t pid = fork();
  if (pid == 0) {
    if (!freopen(out.c_str(), "w", stdout) || !freopen(err.c_str(), "w", stderr)) _exit(127);
    std::vector<char*> argv;
    for (auto a : args) argv.push_back(strdup(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

inline int reap(pid_t pid) {
  int st = 0;
  waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// A mosquitto broker on 127.0.0.1, anonymous, no persistence.
class broker {
 public:
  explicit broker(const std::string& name, int port = 0) : name_(name), port_(port) { start(); }
  ~broker() { kill_now(); }
  int port() const { return port_; }
  std::string url() const { return "mqtt://127.0.0.1:" + std::to_string(port_); }
  void start() {
    fs::create_directories(artifacts);
    for (int attempt = 0; attempt < 5 && pid_ <= 0; ++attempt) {
      if (port_ == 0 || attempt > 0) port_ = free_port();
      const std::string conf = artifacts + "/" + name_ + ".conf";
      std::ofstream(conf) << "listener " << port_
                          << " 127.0.0.1\nallow_anonymous true\npersistence false\nset_tcp_nodelay true\n";
      pid_ = spawn({broker_binary, "-c", conf}, "/dev/null", artifacts + "/" + name_ + ".broker.log");
      for (int i = 0; i < 200; ++i) {
        const int fd = connect_to(port_);
        if (fd >= 0) {
          ::close(fd);
          return;
        }
        int st = 0;
        if (waitpid(pid_, &st, WNOHANG) == pid_) {  // the port was taken meanwhile
          pid_ = -1;
          break;
        }
        std::this_thread::sleep_for(10ms);
      }
    }
  }
  /// Restarts on the same port.
  void restart() {
    kill_now();
    const int keep = port_;
    for (int i = 0; i < 50 && pid_ <= 0; ++i) {
      pid_ = spawn({broker_binary, "-c", artifacts + "/" + name_ + ".conf"}, "/dev/null",
                   artifacts + "/" + name_ + ".broker2.log");
      for (int k = 0; k < 100; ++k) {
        const int fd = connect_to(keep);
        if (fd >= 0) {
          ::close(fd);
          return;
        }
        std::this_thread::sleep_for(10ms);
      }
    }
  }
  void signal(int sig) {
    if (pid_ > 0) ::kill(pid_, sig);
  }
  void kill_now() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGCONT);
    ::kill(pid_, SIGKILL);
    reap(pid_);
    pid_ = -1;
  }
  bool running() const { return pid_ > 0; }

 private:
  std::string name_;
  int port_;
  pid_t pid_ = -1;
};

// mosquitto_sub -v on some topics, its lines ("topic payload") in a file; ready once a probe message came back.
class subscriber {
 public:
  subscriber(const broker& b, const std::string& name, const std::vector<std::string>& topics)
      : out_(artifacts + "/" + name + ".sub") {
    std::vector<std::string> args = {sub_binary, "-h", "127.0.0.1", "-p", std::to_string(b.port()), "-v", "-q", "1"};
    for (const auto& t : topics) {
      args.push_back("-t");
      args.push_back(t);
    }
    args.insert(args.end(), {"-t", "probe/" + name});
    fs::remove(out_);  // a previous run's file would look ready
    pid_ = spawn(args, out_, out_ + ".err");
    for (int i = 0; i < 100 && !ready(); ++i) {
      run_command(std::string(pub_binary) + " -h 127.0.0.1 -p " + std::to_string(b.port()) + " -t probe/" + name +
                  " -m ready");
      std::this_thread::sleep_for(50ms);
    }
  }
  ~subscriber() { stop(); }
  bool ready() const { return read_text(out_).find(" ready\n") != std::string::npos; }
  void stop() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGTERM);
    reap(pid_);
    pid_ = -1;
  }
  /// Waits until a line on `topic` came (up to `timeout`).
  bool wait_for(const std::string& topic, std::chrono::milliseconds timeout) const {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      if (read_text(out_).find("\n" + topic + " ") != std::string::npos) return true;
      std::this_thread::sleep_for(20ms);
    }
    return false;
  }
  /// The payloads on `topic`, in arrival order.
  std::vector<std::string> payloads(const std::string& topic) const {
    std::vector<std::string> v;
    std::ifstream f(out_);
    std::string l;
    while (std::getline(f, l))
      if (l.rfind(topic + " ", 0) == 0) v.push_back(l.substr(topic.size() + 1));
    return v;
  }

 private:
  std::string out_;
  pid_t pid_ = -1;
};

}  // namespace mqtt_test
