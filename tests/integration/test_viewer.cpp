// SPDX-License-Identifier: MIT
// The network server and viewer with real parts (issue 5): `earshot run --serve` streaming a simulated scene,
// a real headless Chromium (Debian's chromium, driven by tests/viewer/viewer_probe.mjs through playwright-core)
// reading the page's own state, a program client on /frames, and stalled and many clients against throughput.
// Artefacts (screenshot, scenes, outputs) go to <build>/test-artifacts/viewer/.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

const std::string artifacts = fs::path(EARSHOT_BINARY).parent_path().string() + "/test-artifacts/viewer";
const std::string source_dir = EARSHOT_SOURCE_DIR;

int run_command(const std::string& cmd) { return std::system(cmd.c_str()); }

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

int free_port() {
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

int connect_to(int port, int rcvbuf = 0) {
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

void send_all(int fd, const std::string& s) {
  std::size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return;
    off += static_cast<std::size_t>(n);
  }
}

std::string read_all(int fd) {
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

std::string dechunk(const std::string& s, bool* complete = nullptr) {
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

http_reply http(int port, const std::string& request) {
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

http_reply get(int port, const std::string& path) {
  return http(port, "GET " + path + " HTTP/1.1\r\nHost: localhost\r\n\r\n");
}

// `earshot run --serve` in the background, on a free port (retried when another process took it).
class served_run {
 public:
  served_run(const std::string& input, const std::string& name, bool realtime, bool serve = true) {
    out_ = artifacts + "/" + name + ".jsonl";
    err_ = artifacts + "/" + name + ".stderr";
    for (int attempt = 0; attempt < 5; ++attempt) {
      port_ = free_port();
      std::vector<std::string> args = {EARSHOT_BINARY, "run", "--config", source_dir + "/configs/roman.conf",
                                       "--input", input, "--output", out_, "--no-progress"};
      if (realtime) args.push_back("--realtime");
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
  bool started() const { return pid_ > 0; }
  int wait_exit() {
    int st = 0;
    if (pid_ > 0) waitpid(pid_, &st, 0);
    pid_ = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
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
  int port_ = 0;
  std::string out_, err_;
};

// A simulated scene: one white-noise source at azimuth 60 (the centre of sector 6 of 36), elevation 0, 1.5 m.
constexpr double source_azimuth_deg = 60.0;
constexpr int source_sector = 6;

std::string scene_audio(double duration_s) {
  fs::create_directories(artifacts);
  const std::string base = artifacts + "/az60_" + std::to_string(static_cast<int>(duration_s));
  if (fs::exists(base + ".wav")) return base + ".wav";
  std::ofstream sc(base + ".scene");
  sc << "scene{\n  duration: " << duration_s
     << "\n  seed: 5\n  snr_db: 30\n  source_1{\n    signal: white\n    level_db: 0\n    motion: fixed\n"
        "    position_1{ azimuth: 60 elevation: 0 distance: 1.5 }\n  }\n}\n";
  sc.close();
  const std::string cmd = std::string(EARSHOT_BINARY) + " simulate --config " + source_dir +
                          "/configs/roman.conf --scene " + base + ".scene --output " + base + ".wav --truth " + base +
                          ".truth.json 2>/dev/null";
  EXPECT_EQ(run_command(cmd), 0) << cmd;
  return base + ".wav";
}

double angle_diff_deg(double a, double b) {
  double d = std::fmod(a - b + 540.0, 360.0) - 180.0;
  return std::abs(d);
}

TEST(viewer_server, endpoints_and_bad_requests) {
  served_run run(scene_audio(6), "endpoints", true);
  ASSERT_TRUE(run.started()) << run.err_text();
  const int port = run.port();
  const auto health = get(port, "/health");
  EXPECT_EQ(health.status, 200);
  EXPECT_EQ(nlohmann::json::parse(health.body), (nlohmann::json{{"status", "ok"}}));
  const auto cfg = get(port, "/config");
  ASSERT_EQ(cfg.status, 200);
  const auto c = nlohmann::json::parse(cfg.body);
  EXPECT_EQ(c["grid"]["points"].size(), 12810u);
  EXPECT_EQ(c["grid"]["num_spheres"], 5);
  EXPECT_EQ(c["mics"].size(), c["num_channels"].get<std::size_t>());
  EXPECT_EQ(c["sectors"]["num_sectors"], 36);
  EXPECT_EQ(get(port, "/").status, 200);
  EXPECT_EQ(get(port, "/vendor/three/build/three.module.js").status, 200) << "npm ci in viewer/ (scripts/setup.sh)";
  EXPECT_EQ(get(port, "/nope").status, 404);
  EXPECT_EQ(get(port, "/../CMakeLists.txt").status, 404);
  EXPECT_EQ(get(port, "/vendor/three/../../package.json").status, 404);
  EXPECT_EQ(http(port, "POST /frames HTTP/1.1\r\nContent-Length: 0\r\n\r\n").status, 405);
  EXPECT_EQ(http(port, "DELETE /health HTTP/1.1\r\n\r\n").status, 405);
  EXPECT_EQ(http(port, "garbage\r\n\r\n").status, 400);
  EXPECT_EQ(http(port, std::string(20000, 'x')).status, 431);
  // Half-open: connect and say nothing, then hang up; and a client that disconnects mid-stream.
  const int idle = connect_to(port);
  const int quitter = connect_to(port);
  send_all(quitter, "GET /events HTTP/1.1\r\n\r\n");
  std::this_thread::sleep_for(300ms);
  ::close(quitter);
  ::close(idle);
  EXPECT_EQ(get(port, "/health").status, 200) << "the server survives bad clients";
  EXPECT_EQ(run.wait_exit(), 0) << run.err_text();
}

TEST(viewer_server, frames_stream_whole_and_in_order) {
  served_run run(scene_audio(6), "frames_stream", true);
  ASSERT_TRUE(run.started()) << run.err_text();
  const int fd = connect_to(run.port());
  send_all(fd, "GET /frames HTTP/1.1\r\nHost: localhost\r\n\r\n");
  const std::string raw = read_all(fd);
  ::close(fd);
  ASSERT_EQ(run.wait_exit(), 0) << run.err_text();
  const std::size_t he = raw.find("\r\n\r\n");
  ASSERT_NE(he, std::string::npos);
  const std::string headers = raw.substr(0, he);
  EXPECT_NE(headers.find("Content-Type: application/x-ndjson"), std::string::npos) << headers;
  EXPECT_NE(headers.find("Transfer-Encoding: chunked"), std::string::npos) << headers;
  bool complete = false;
  const std::string body = dechunk(raw.substr(he + 4), &complete);
  EXPECT_TRUE(complete) << "the stream ends with the last chunk";
  std::map<std::int64_t, std::string> file_lines;
  for (const auto& l : run.raw_lines()) {
    const auto j = nlohmann::json::parse(l);
    if (j["type"] == "frame") file_lines[j["frame"].get<std::int64_t>()] = l;
  }
  ASSERT_GT(file_lines.size(), 100u);
  std::istringstream in(body);
  std::string l;
  std::int64_t expect = -1, received = 0;
  while (std::getline(in, l)) {
    const auto j = nlohmann::json::parse(l);  // throws (fails) on a partial line
    const std::int64_t k = j["frame"].get<std::int64_t>();
    if (expect >= 0) {
      ASSERT_EQ(k, expect) << "frames in order, none missing";
    }
    expect = k + 1;
    ASSERT_EQ(l, file_lines[k]) << "the same line as the output file";
    ++received;
  }
  EXPECT_EQ(expect, file_lines.rbegin()->first + 1) << "up to the last frame";
  EXPECT_GE(received, static_cast<std::int64_t>(file_lines.size()) - 10) << "connected within the first frames";
  EXPECT_EQ(run.stats()["net_dropped_frames"], 0);
}

TEST(viewer_browser, chromium_sees_the_source) {
  ASSERT_TRUE(fs::exists("/usr/bin/chromium")) << "chromium is missing: run scripts/setup.sh full";
  ASSERT_TRUE(fs::exists(source_dir + "/viewer/node_modules/playwright-core"))
      << "viewer/node_modules is missing: run scripts/setup.sh (npm ci in viewer/)";
  served_run run(scene_audio(30), "browser", true);
  ASSERT_TRUE(run.started()) << run.err_text();
  const std::string shot = artifacts + "/viewer.png", out = artifacts + "/browser_probe.json";
  const std::string cmd = "node " + source_dir + "/tests/viewer/viewer_probe.mjs http://127.0.0.1:" +
                          std::to_string(run.port()) + "/ " + shot + " 3 > " + out + " 2>" + artifacts +
                          "/browser_probe.stderr";
  const int rc = run_command(cmd);
  const std::string text = read_text(out);
  ASSERT_EQ(rc, 0) << cmd << "\n" << text << read_text(artifacts + "/browser_probe.stderr");
  const auto r = nlohmann::json::parse(text);
  ASSERT_TRUE(r["ok"].get<bool>()) << text;
  const auto& st = r["state"];
  const double rate = r["rate_fps"].get<double>();
  std::printf("browser: %.2f frames/s, reddest azimuth %.2f, sector max %d (az %.1f), webgl %s\n", rate,
              st["reddest_point_azimuth"].get<double>(), st["sector_max"]["sector"].get<int>(),
              st["sector_max"]["azimuth"].get<double>(), st["webgl"].dump().c_str());
  EXPECT_NEAR(rate, 20.0, 2.0) << "frames arrive at the hop rate (50 ms)";
  EXPECT_LT(angle_diff_deg(st["reddest_point_azimuth"].get<double>(), source_azimuth_deg), 10.0) << text.substr(0, 2000);
  EXPECT_EQ(st["sector_max"]["sector"].get<int>(), source_sector) << st["sector_max"].dump();
  EXPECT_TRUE(st["errors"].empty()) << st["errors"].dump();
  for (const auto& e : r["console_errors"])  // the EventSource's reconnect after the run ended is expected
    EXPECT_NE(e.get<std::string>().find("ERR_CONNECTION_REFUSED"), std::string::npos) << e;
  EXPECT_FALSE(st["webgl"].is_null()) << "WebGL context";
  EXPECT_GT(fs::file_size(shot), 10000u) << "screenshot " << shot;
  EXPECT_EQ(run.wait_exit(), 0) << run.err_text();
}

TEST(viewer_server, stalled_and_many_clients_do_not_slow_the_pipeline) {
  const std::string input = scene_audio(40);
  // Best of three runs each, to ride out other load on the machine.
  auto factor_of = [](served_run& r) {
    r.wait_exit();
    return r.stats()["realtime_factor"].get<double>();
  };
  double base = 0;
  for (int i = 0; i < 3; ++i) {
    served_run r(input, "throughput_base", false);
    ASSERT_TRUE(r.started()) << r.err_text();
    base = std::max(base, factor_of(r));
  }
  double loaded = 0;
  nlohmann::json loaded_stats;
  for (int i = 0; i < 3; ++i) {
    served_run r(input, "throughput_loaded", false);
    ASSERT_TRUE(r.started()) << r.err_text();
    // A stalled client on each stream (tiny receive buffer, never reads) and 20 that read.
    const int stalled_events = connect_to(r.port(), 4096), stalled_frames = connect_to(r.port(), 4096);
    send_all(stalled_events, "GET /events HTTP/1.1\r\n\r\n");
    send_all(stalled_frames, "GET /frames HTTP/1.1\r\n\r\n");
    std::vector<std::thread> readers;
    std::atomic<std::size_t> bytes{0};
    for (int k = 0; k < 20; ++k)
      readers.emplace_back([&, k] {
        const int fd = connect_to(r.port());
        send_all(fd, k % 2 ? "GET /events HTTP/1.1\r\n\r\n" : "GET /frames HTTP/1.1\r\n\r\n");
        bytes += read_all(fd).size();
        ::close(fd);
      });
    const double f = factor_of(r);
    for (auto& t : readers) t.join();
    ::close(stalled_events);
    ::close(stalled_frames);
    EXPECT_GT(bytes.load(), 1000000u);
    if (f > loaded) {
      loaded = f;
      loaded_stats = r.stats();
    }
  }
  std::printf("realtime factor: no client %.2f, stalled + 20 clients %.2f (%.1f%%); net_dropped_frames %s\n", base,
              loaded, 100.0 * (loaded / base - 1.0), loaded_stats["net_dropped_frames"].dump().c_str());
  // Speed is a benchmark here, not a timed test (project standards): ctest runs two tests at once on two cores,
  // so a 10% wall-clock comparison is noise (runs measured -11% to +35%). The ratio is printed and recorded in
  // docs/BENCHMARKS.md; the test only catches a pipeline that clients really slow down (to half speed or worse).
  EXPECT_GT(loaded, 0.5 * base) << "clients must not stall the pipeline";
  EXPECT_GT(loaded_stats["net_dropped_frames"].get<std::uint64_t>(), 0u) << loaded_stats.dump();
  EXPECT_EQ(loaded_stats["net_clients"].size(), 22u) << loaded_stats.dump();
  bool stalled_counted = false;
  for (const auto& c : loaded_stats["net_clients"])
    if (c["dropped_frames"].get<std::uint64_t>() > 0) stalled_counted = true;
  EXPECT_TRUE(stalled_counted) << loaded_stats["net_clients"].dump();
}

}  // namespace
