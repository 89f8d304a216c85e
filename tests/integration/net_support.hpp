// SPDX-License-Identifier: MIT
// Test helpers for the network server (tests/integration): real sockets on 127.0.0.1, a minimal HTTP client,
// and `earshot run --serve` started in the background on a free port.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace net_test {

using namespace std::chrono_literals;

inline int run_command(const std::string& cmd) { return std::system(cmd.c_str()); }

inline std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The audio of a simulated scene, made once per folder and duration: one white-noise source at azimuth 60 (the
// centre of sector 6 of 36), elevation 0, 1.5 m. Made under names of its own and renamed into place, since ctest
// runs other test processes that may want the same file at once. Returns the WAV's path.
inline std::string scene_audio(const std::string& folder, double duration_s) {
  namespace fs = std::filesystem;
  fs::create_directories(folder);
  const std::string base = folder + "/az60_" + std::to_string(static_cast<int>(duration_s));
  if (fs::exists(base + ".wav")) return base + ".wav";
  const std::string tmp = base + "." + std::to_string(::getpid());
  std::ofstream sc(tmp + ".scene");
  sc << "scene{\n  duration: " << duration_s
     << "\n  seed: 5\n  snr_db: 30\n  source_1{\n    signal: white\n    level_db: 0\n    motion: fixed\n"
        "    position_1{ azimuth: 60 elevation: 0 distance: 1.5 }\n  }\n}\n";
  sc.close();
  fs::rename(tmp + ".scene", base + ".scene");
  const std::string cmd = std::string(EARSHOT_BINARY) + " simulate --config " + EARSHOT_SOURCE_DIR +
                          "/configs/roman.conf --scene " + base + ".scene --output " + tmp + ".wav --truth " + tmp +
                          ".truth.json 2>/dev/null";
  if (run_command(cmd) != 0) return "";
  fs::rename(tmp + ".truth.json", base + ".truth.json");
  fs::rename(tmp + ".wav", base + ".wav");
  return base + ".wav";
}

inline int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

inline int connect_to(int port, int rcvbuf = 0) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (rcvbuf > 0) ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

inline void send_all(int fd, const std::string& s) {
  std::size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return;
    off += static_cast<std::size_t>(n);
  }
}

inline std::string read_all(int fd) {
  std::string out;
  char buf[65536];
  for (;;) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

// One whole HTTP exchange: status code and body (de-chunked when chunked).
struct http_reply {
  int status = 0;
  std::string headers, body;
};

inline std::string dechunk(const std::string& s, bool* complete = nullptr) {
  std::string out;
  std::size_t pos = 0;
  if (complete) *complete = false;
  while (pos < s.size()) {
    const std::size_t eol = s.find("\r\n", pos);
    if (eol == std::string::npos) break;
    const std::size_t n = std::stoul(s.substr(pos, eol - pos), nullptr, 16);
    if (n == 0) {
      if (complete) *complete = true;
      break;
    }
    if (eol + 2 + n + 2 > s.size()) break;
    out.append(s, eol + 2, n);
    pos = eol + 2 + n + 2;
  }
  return out;
}

inline http_reply http(int port, const std::string& request) {
  http_reply r;
  const int fd = connect_to(port);
  if (fd < 0) return r;
  send_all(fd, request);
  const std::string raw = read_all(fd);
  ::close(fd);
  const std::size_t he = raw.find("\r\n\r\n");
  if (raw.size() < 12 || he == std::string::npos) return r;
  r.status = std::stoi(raw.substr(9, 3));
  r.headers = raw.substr(0, he);
  r.body = raw.substr(he + 4);
  if (r.headers.find("Transfer-Encoding: chunked") != std::string::npos) r.body = dechunk(r.body);
  return r;
}

inline http_reply get(int port, const std::string& path) {
  return http(port, "GET " + path + " HTTP/1.1\r\nHost: localhost\r\n\r\n");
}

// `earshot run --serve` in the background, on a free port (retried when another process took it).
class served_run {
 public:
  // Output and stderr go to out_base + ".jsonl" and ".stderr". Extra arguments are appended to the command.
  served_run(const std::string& input, const std::string& out_base, bool realtime, bool serve = true,
             const std::vector<std::string>& extra = {}) {
    out_ = out_base + ".jsonl";
    err_ = out_base + ".stderr";
    for (int attempt = 0; attempt < 5; ++attempt) {
      port_ = free_port();
      std::vector<std::string> args = {EARSHOT_BINARY, "run", "--config", std::string(EARSHOT_SOURCE_DIR) + "/configs/roman.conf",
                                       "--input", input, "--output", out_, "--no-progress"};
      if (realtime) args.push_back("--realtime");
      args.insert(args.end(), extra.begin(), extra.end());
      if (serve) {
        args.push_back("--serve");
        args.push_back(std::to_string(port_));
      }
      pid_ = fork();
      if (pid_ == 0) {
        if (!freopen(err_.c_str(), "w", stderr)) _exit(127);
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        execv(argv[0], argv.data());
        _exit(127);
      }
      if (!serve) return;
      for (int i = 0; i < 200; ++i) {
        if (get(port_, "/health").status == 200) return;
        int st = 0;
        if (waitpid(pid_, &st, WNOHANG) == pid_) {
          pid_ = -1;
          break;
        }
        std::this_thread::sleep_for(25ms);
      }
      if (pid_ > 0) return;
    }
  }
  ~served_run() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      wait_exit();
    }
  }
  int port() const { return port_; }
  /// The process is still running (it has neither exited nor been killed).
  bool alive() {
    if (pid_ <= 0) return false;
    int st = 0;
    if (waitpid(pid_, &st, WNOHANG) == pid_) {
      exit_status_ = WIFEXITED(st) ? WEXITSTATUS(st) : (WIFSIGNALED(st) ? 128 + WTERMSIG(st) : -1);
      pid_ = -1;
      return false;
    }
    return true;
  }
  int exit_status() const { return exit_status_; }
  /// SIGTERM, then the exit code (0 expected: SIGTERM is a clean end).
  int terminate() {
    if (pid_ > 0) kill(pid_, SIGTERM);
    return wait_exit();
  }
  bool started() const { return pid_ > 0; }
  int wait_exit() {
    if (pid_ <= 0) return exit_status_;
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
    exit_status_ = WIFEXITED(st) ? WEXITSTATUS(st) : (WIFSIGNALED(st) ? 128 + WTERMSIG(st) : -1);
    return exit_status_;
  }
  std::vector<nlohmann::json> lines() const {
    std::vector<nlohmann::json> v;
    std::ifstream f(out_);
    std::string l;
    while (std::getline(f, l)) v.push_back(nlohmann::json::parse(l));
    return v;
  }
  std::vector<std::string> raw_lines() const {
    std::vector<std::string> v;
    std::ifstream f(out_);
    std::string l;
    while (std::getline(f, l)) v.push_back(l);
    return v;
  }
  nlohmann::json stats() const {
    for (const auto& j : lines())
      if (j["type"] == "stats") return j;
    return {};
  }
  std::string err_text() const { return read_text(err_); }

 private:
  pid_t pid_ = -1;
  int port_ = 0, exit_status_ = -1;
  std::string out_, err_;
};

}  // namespace net_test
