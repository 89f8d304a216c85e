// SPDX-License-Identifier: MIT
// libFuzzer target: the HTTP request parser of `earshot run --serve` (io/net_server.hpp), through the real
// server: one net_server on 127.0.0.1 (any free port) for the whole session, each input sent on a fresh
// connection, then our side closed for writing. The server must answer with a whole status line, or close
// without a word (an incomplete request whose client went away), and stay up: the next input connects again.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "earshot/io/net_server.hpp"

namespace {

earshot::net_server& server() {
  static std::unique_ptr<earshot::net_server> s = [] {
    earshot::net_server_options o;
    o.port = 0;
    o.viewer_dir = EARSHOT_VIEWER_DIR;
    o.request_timeout_s = 1.0;
    return std::make_unique<earshot::net_server>(o, nlohmann::json{{"fuzz", true}});
  }();
  return *s;
}

// One exchange on a fresh connection; false when neither a reply nor a close came within 8 s.
bool exchange(const std::uint8_t* data, std::size_t size) {
  const int port = server().port();
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) std::abort();
  // Each connection from another loopback source address (127.1.0.1 ... 127.1.255.254, then again): the port
  // pairs of earlier connections still in TIME_WAIT (tens of thousands at 1,000 inputs a second) never collide.
  static std::uint32_t next_source = 0;
  sockaddr_in from{};
  from.sin_family = AF_INET;
  from.sin_addr.s_addr = htonl(0x7F010001u + (next_source++ % 0xFFFEu));
  // The local port is picked at connect() for the whole 4-tuple, not at bind() for the address alone: bind()
  // with port 0 would need a port free of every socket on that address, TIME_WAIT ones included, and after
  // about 1.27 million inputs none was (connect() then failed with 128,855 sockets in TIME_WAIT).
  const int late_port = 1;
  ::setsockopt(fd, IPPROTO_IP, IP_BIND_ADDRESS_NO_PORT, &late_port, sizeof late_port);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) != 0) std::abort();
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    // A signal (libFuzzer's own timers) interrupts a blocking connect() without stopping it: wait for it to end.
    int err = errno;
    if (err == EINTR) {
      pollfd w{fd, POLLOUT, 0};
      socklen_t len = sizeof err;
      err = ETIMEDOUT;
      for (int tries = 0; tries < 100; ++tries) {
        const int r = ::poll(&w, 1, 8000);
        if (r < 0 && errno == EINTR) continue;
        if (r > 0) ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
        break;
      }
    }
    if (err != 0) {  // the server is gone, or no port pair
      std::fprintf(stderr, "fuzz_http: connect: %s\n", std::strerror(err));
      std::abort();
    }
  }
  for (std::size_t off = 0; off < size;) {
    const ssize_t n = ::send(fd, data + off, size - off, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server answered early and closed (400, 414, 431)
    off += static_cast<std::size_t>(n);
  }
  ::shutdown(fd, SHUT_WR);
  std::string reply;
  char buf[4096];
  bool answered = true;
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 8000) <= 0) {
      answered = false;
      break;
    }
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    reply.append(buf, static_cast<std::size_t>(n));
    if (reply.size() > 4 * 1024 * 1024) break;  // a page or /config: enough
    // A stream (/frames, /events) stays open with nothing published: its head is the whole answer.
    const std::size_t head = reply.find("\r\n\r\n");
    if (head != std::string::npos &&
        (reply.find("application/x-ndjson") < head || reply.find("text/event-stream") < head))
      break;
  }
  // Closed with a reset where it can be (fewer TIME_WAIT entries). Without this and the varied source address,
  // after about 86,000 inputs (two minutes) the 4-tuples still in TIME_WAIT made connect() fail, and a SYN that
  // met one waited for its retransmission (the lone 3 s and 8 s stalls seen before).
  const linger reset{1, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_LINGER, &reset, sizeof reset);
  ::close(fd);
  if (!reply.empty() && (reply.size() < 12 || reply.compare(0, 9, "HTTP/1.1 ") != 0)) std::abort();
  return answered;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // Silence for 8 s is a hang only when the same input meets it twice (a lone stall is the machine's).
  if (!exchange(data, size) && !exchange(data, size)) std::abort();
  return 0;
}
