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

#include <cstddef>
#include <cstdint>
#include <cstdlib>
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

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const int port = server().port();
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) std::abort();
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) std::abort();  // the server is gone
  for (std::size_t off = 0; off < size;) {
    const ssize_t n = ::send(fd, data + off, size - off, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server answered early and closed (400, 414, 431)
    off += static_cast<std::size_t>(n);
  }
  ::shutdown(fd, SHUT_WR);
  std::string reply;
  char buf[4096];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 8000) <= 0) std::abort();  // neither a reply nor a close in 8 s: the server hangs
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
  ::close(fd);
  if (!reply.empty() && (reply.size() < 12 || reply.compare(0, 9, "HTTP/1.1 ") != 0)) std::abort();
  return 0;
}
