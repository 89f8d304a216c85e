// SPDX-License-Identifier: MIT
// The HTTP server of `earshot run --serve` under bad and awkward clients (issue 5): real sockets on 127.0.0.1
// against a real earshot process streaming a scene in real time. Unknown paths, wrong methods, garbage, a
// request line without a version, oversized heads, WebSocket upgrades (not offered: the page's stream is SSE),
// a stalled half-sent request, clients that vanish, half-close, a request body nobody reads, and many clients
// at once. After all of it the process must still be running, answer /health, and end cleanly.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/tcp.h>
#include <poll.h>

#include <atomic>
#include <filesystem>
#include <memory>
#include <random>

#include "net_support.hpp"

namespace {

namespace fs = std::filesystem;
using namespace net_test;

const std::string artifacts = fs::path(EARSHOT_BINARY).parent_path().string() + "/test-artifacts/http";

std::string scene_audio() {
  const std::string wav = net_test::scene_audio(artifacts, 90);
  EXPECT_FALSE(wav.empty()) << "earshot simulate failed";
  return wav;
}

// Reads until the peer closes or `timeout` passes; `closed` tells which.
std::string read_until_closed(int fd, std::chrono::milliseconds timeout, bool* closed) {
  std::string out;
  *closed = false;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return out;
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) continue;
    char buf[65536];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) {
      *closed = true;
      return out;
    }
    out.append(buf, static_cast<std::size_t>(n));
  }
}

int status_of(const std::string& raw) {
  if (raw.size() < 12 || raw.compare(0, 9, "HTTP/1.1 ") != 0) return 0;
  return std::atoi(raw.substr(9, 3).c_str());
}

// One request on a fresh connection, with a deadline: the status, or 0 when no whole status line came in time.
int status_within(int port, const std::string& request, std::chrono::milliseconds timeout, std::string* raw = nullptr) {
  const int fd = connect_to(port);
  if (fd < 0) return -1;
  send_all(fd, request);
  bool closed = false;
  const std::string r = read_until_closed(fd, timeout, &closed);
  ::close(fd);
  if (raw) *raw = r;
  return closed ? status_of(r) : 0;
}

// Each case gets its own earshot (ctest runs the cases as separate processes, in parallel), named after it.
class http_robustness : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    run_ = std::make_unique<served_run>(scene_audio(), artifacts + "/" + name, true);
    ASSERT_TRUE(run_->started()) << run_->err_text();
  }
  void TearDown() override {
    // After every case: still running, answering, and it ends cleanly on SIGTERM with its stats line.
    ASSERT_TRUE(run_->alive()) << "earshot exited with " << run_->exit_status() << "\n" << run_->err_text();
    EXPECT_EQ(status_within(run_->port(), "GET /health HTTP/1.1\r\n\r\n", 2000ms), 200);
    EXPECT_EQ(run_->terminate(), 0) << "SIGTERM is a clean end\n" << run_->err_text();
    const auto st = run_->stats();
    EXPECT_FALSE(st.is_null()) << "a stats line at the end";
    EXPECT_GE(st.value("net_clients_served", 0), min_served_) << st.dump();
  }
  int port() const { return run_->port(); }
  std::unique_ptr<served_run> run_;
  int min_served_ = 1;
};

TEST_F(http_robustness, unknown_paths_get_404) {
  std::string raw;
  EXPECT_EQ(status_within(port(), "GET /nope HTTP/1.1\r\nHost: x\r\n\r\n", 2000ms, &raw), 404);
  EXPECT_NE(raw.find("\"status\":404"), std::string::npos) << raw;
  EXPECT_EQ(status_within(port(), "GET /../../etc/passwd HTTP/1.1\r\n\r\n", 2000ms), 404);
  EXPECT_EQ(status_within(port(), "GET /%2e%2e/CMakeLists.txt HTTP/1.1\r\n\r\n", 2000ms), 404);
  EXPECT_EQ(status_within(port(), "GET /node_modules/three/package.json HTTP/1.1\r\n\r\n", 2000ms), 404);
  EXPECT_EQ(status_within(port(), "GET /vendor/three/../../../package.json HTTP/1.1\r\n\r\n", 2000ms), 404);
  EXPECT_EQ(status_within(port(), "GET /frames/extra HTTP/1.1\r\n\r\n", 2000ms), 404);
}

TEST_F(http_robustness, wrong_methods_get_405_with_allow) {
  std::string raw;
  EXPECT_EQ(status_within(port(), "POST /health HTTP/1.1\r\nContent-Length: 0\r\n\r\n", 2000ms, &raw), 405);
  EXPECT_NE(raw.find("Allow: GET"), std::string::npos) << raw;
  EXPECT_EQ(status_within(port(), "PUT / HTTP/1.1\r\n\r\n", 2000ms), 405);
  EXPECT_EQ(status_within(port(), "DELETE /frames HTTP/1.1\r\n\r\n", 2000ms), 405);
  EXPECT_EQ(status_within(port(), "OPTIONS /events HTTP/1.1\r\n\r\n", 2000ms), 405);
}

TEST_F(http_robustness, garbage_and_bad_request_lines_get_400_at_once) {
  // Each answered well within a second: the request line is judged as soon as it is complete.
  EXPECT_EQ(status_within(port(), "garbage\r\n\r\n", 1000ms), 400);
  EXPECT_EQ(status_within(port(), "GET /\r\n\r\n", 1000ms), 400) << "no HTTP version";
  EXPECT_EQ(status_within(port(), "GET / HTTP/1.1 extra\r\n\r\n", 1000ms), 400);
  EXPECT_EQ(status_within(port(), "GET  HTTP/1.1\r\n\r\n", 1000ms), 400);
  EXPECT_EQ(status_within(port(), "GET http://example.com/ HTTP/1.1\r\n\r\n", 1000ms), 400);
  EXPECT_EQ(status_within(port(), "GET / HTTP/2.0\r\n\r\n", 1000ms), 505);
  EXPECT_EQ(status_within(port(), "\r\n\r\n", 1000ms), 400);
  std::mt19937 rng(7);
  for (int k = 0; k < 20; ++k) {
    std::string junk(200 + k * 50, '\0');
    for (char& c : junk) c = static_cast<char>(rng());
    junk += "\r\n\r\n";
    const int s = status_within(port(), junk, 1000ms);
    EXPECT_EQ(s, 400) << "garbage " << k;
  }
  // A bare-LF request is accepted (lenient clients).
  EXPECT_EQ(status_within(port(), "GET /health HTTP/1.0\n\n", 1000ms), 200);
}

TEST_F(http_robustness, oversized_heads_get_431_or_414) {
  EXPECT_EQ(status_within(port(), "GET / HTTP/1.1\r\nX-Big: " + std::string(20000, 'a') + "\r\n\r\n", 2000ms), 431);
  EXPECT_EQ(status_within(port(), "GET /" + std::string(5000, 'a') + " HTTP/1.1\r\n\r\n", 2000ms), 414);
  // A 2,049-character target in one packet with its headers (the whole head at once) is 414 too, not 404; a
  // request line of 2,048 bytes is still served (404 for this path).
  EXPECT_EQ(status_within(port(), "GET /" + std::string(2048, 'a') + " HTTP/1.1\r\nHost: x\r\n\r\n", 2000ms), 414);
  EXPECT_EQ(status_within(port(), "GET /" + std::string(2048 - 14, 'a') + " HTTP/1.1\r\nHost: x\r\n\r\n", 2000ms), 404);
  std::string many = "GET / HTTP/1.1\r\n";
  for (int i = 0; i < 2000; ++i) many += "X-" + std::to_string(i) + ": y\r\n";
  EXPECT_EQ(status_within(port(), many + "\r\n", 2000ms), 431);
}

TEST_F(http_robustness, websocket_upgrade_gets_a_clear_400) {
  const std::string upgrade =
      "GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
      "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
  std::string raw;
  EXPECT_EQ(status_within(port(), upgrade, 2000ms, &raw), 400);
  EXPECT_NE(raw.find("WebSocket is not supported"), std::string::npos) << raw;
  EXPECT_EQ(raw.find("101 Switching"), std::string::npos);
  // A client that sends WebSocket frames anyway (masked binary frames of junk) after its upgrade request.
  std::string frames = upgrade;
  std::mt19937 rng(3);
  for (int k = 0; k < 50; ++k) {
    frames += static_cast<char>(0x82);
    frames += static_cast<char>(0x80 | 100);
    for (int i = 0; i < 104; ++i) frames += static_cast<char>(rng());
  }
  EXPECT_EQ(status_within(port(), frames, 2000ms), 400);
  EXPECT_EQ(status_within(port(), "GET /frames HTTP/1.1\r\nUPGRADE: WebSocket\r\n\r\n", 2000ms), 400)
      << "header names are case-insensitive";
}

TEST_F(http_robustness, a_stalled_half_request_does_not_block_others_and_is_closed) {
  const int stalled = connect_to(port());
  ASSERT_GE(stalled, 0);
  send_all(stalled, "GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Half: ");
  const auto t0 = std::chrono::steady_clock::now();
  // Others are served meanwhile, promptly.
  for (int i = 0; i < 5; ++i) EXPECT_EQ(status_within(port(), "GET /health HTTP/1.1\r\n\r\n", 1000ms), 200);
  EXPECT_EQ(status_within(port(), "GET /config HTTP/1.1\r\n\r\n", 3000ms), 200);
  // The stalled one gets 408 and is closed after the request timeout (5 s).
  bool closed = false;
  const std::string r = read_until_closed(stalled, 12000ms, &closed);
  const double after_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ::close(stalled);
  EXPECT_TRUE(closed) << "still open after " << after_s << " s";
  EXPECT_EQ(status_of(r), 408) << r;
  EXPECT_GT(after_s, 4.0) << "closed by the timeout, not at once";
  EXPECT_LT(after_s, 9.0);
}

TEST_F(http_robustness, clients_that_vanish) {
  for (int i = 0; i < 50; ++i) {  // connect and close at once
    const int fd = connect_to(port());
    ASSERT_GE(fd, 0);
    ::close(fd);
  }
  for (int i = 0; i < 20; ++i) {  // connect and reset (RST instead of FIN)
    const int fd = connect_to(port());
    ASSERT_GE(fd, 0);
    linger l{1, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_LINGER, &l, sizeof l);
    send_all(fd, "GET /con");
    ::close(fd);
  }
  for (int i = 0; i < 20; ++i) {  // a stream that is reset mid-way
    const int fd = connect_to(port());
    send_all(fd, i % 2 ? "GET /events HTTP/1.1\r\n\r\n" : "GET /frames HTTP/1.1\r\n\r\n");
    char buf[512];
    [[maybe_unused]] const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    linger l{1, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_LINGER, &l, sizeof l);
    ::close(fd);
  }
  // A big reply (/config) the client walks away from without reading.
  for (int i = 0; i < 5; ++i) {
    const int fd = connect_to(port(), 4096);
    send_all(fd, "GET /config HTTP/1.1\r\n\r\n");
    std::this_thread::sleep_for(50ms);
    ::close(fd);
  }
}

TEST_F(http_robustness, half_close_and_an_unread_body_still_get_their_reply) {
  {  // the request, then shutdown(SHUT_WR): the reply still comes
    const int fd = connect_to(port());
    send_all(fd, "GET /health HTTP/1.1\r\n\r\n");
    ::shutdown(fd, SHUT_WR);
    bool closed = false;
    const std::string r = read_until_closed(fd, 2000ms, &closed);
    ::close(fd);
    EXPECT_TRUE(closed);
    EXPECT_EQ(status_of(r), 200) << r;
  }
  {  // a 1 MB body the server never reads: a whole 405 reply, not a reset
    const int fd = connect_to(port());
    std::thread writer(
        [fd] { send_all(fd, "POST /health HTTP/1.1\r\nContent-Length: 1000000\r\n\r\n" + std::string(1000000, 'b')); });
    bool closed = false;
    const std::string r = read_until_closed(fd, 5000ms, &closed);
    writer.join();
    ::close(fd);
    EXPECT_EQ(status_of(r), 405) << r.substr(0, 200);
  }
}

TEST_F(http_robustness, many_clients_at_once) {
  // 100 requests in parallel, and 30 streams that read a little and leave.
  std::atomic<int> ok{0}, streams_ok{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < 100; ++i)
    threads.emplace_back([&] {
      if (status_within(port(), "GET /health HTTP/1.1\r\n\r\n", 5000ms) == 200) ++ok;
    });
  for (int i = 0; i < 30; ++i)
    threads.emplace_back([&, i] {
      const int fd = connect_to(port());
      send_all(fd, i % 2 ? "GET /events HTTP/1.1\r\n\r\n" : "GET /frames HTTP/1.1\r\n\r\n");
      std::string got;
      char buf[4096];
      const auto deadline = std::chrono::steady_clock::now() + 5s;
      while (got.size() < 2000 && std::chrono::steady_clock::now() < deadline) {
        pollfd p{fd, POLLIN, 0};
        if (::poll(&p, 1, 200) <= 0) continue;
        const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
        if (n <= 0) break;
        got.append(buf, static_cast<std::size_t>(n));
      }
      ::close(fd);
      if (status_of(got) == 200 && got.size() >= 2000) ++streams_ok;
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(ok.load(), 100);
  EXPECT_EQ(streams_ok.load(), 30);
  min_served_ = 130;
  // Beyond the limit (256 connections), the connection idle longest gives way to a newcomer (with a 408), so
  // /health stays answerable at once (tests/integration/test_hardening.cpp holds the flood of reconnections).
  std::vector<int> idle;
  for (int i = 0; i < 300; ++i) {
    const int fd = connect_to(port());
    if (fd >= 0) idle.push_back(fd);
  }
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(status_within(port(), "GET /health HTTP/1.1\r\n\r\n", 2000ms), 200);
  bool closed = false;
  EXPECT_EQ(status_of(read_until_closed(idle.front(), 2000ms, &closed)), 408);  // the first idle one gave way
  for (int fd : idle) ::close(fd);
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(status_within(port(), "GET /health HTTP/1.1\r\n\r\n", 2000ms), 200);
}

}  // namespace
