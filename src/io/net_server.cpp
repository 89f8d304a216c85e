// SPDX-License-Identifier: MIT
#include "earshot/io/net_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

#include "earshot/core/error.hpp"
#include "earshot/io/json_lines.hpp"

namespace earshot {

namespace {

using clock_type = std::chrono::steady_clock;
using shared_text = std::shared_ptr<const std::string>;

constexpr std::size_t max_request_bytes = 8192;
constexpr std::size_t max_clients = 256;
constexpr std::size_t max_request_line_bytes = 2048;  // longer (CR LF not counted): 414, whole or in pieces
constexpr int max_reads_per_round = 16;               // 64 KB: a client that floods the server cannot starve the others

enum class client_kind { request, oneshot, ndjson, sse };

struct client {
  int fd = -1;
  std::uint64_t id = 0;
  client_kind kind = client_kind::request;
  std::string path;
  std::string in;
  shared_text cur;  // being written
  std::size_t off = 0;
  bool finishing = false;    // the final bytes are queued; shut down when written
  bool read_closed = false;  // the client sent FIN (half-close); a reply still in flight is delivered
  bool lingering = false;    // reply written and our side shut down; reading until the client closes
  clock_type::time_point since, reply_since, linger_until;
  // Guarded by impl::mutex_ once the client is listed.
  std::deque<shared_text> queue;
  std::uint64_t sent = 0, dropped = 0;
};

std::string chunk(const std::string& payload) {
  char head[24];
  std::snprintf(head, sizeof head, "%zx\r\n", payload.size());
  std::string s(head);
  s.reserve(s.size() + payload.size() + 2);
  s += payload;
  s += "\r\n";
  return s;
}

const char* reason_of(int status) {
  switch (status) {
    case 200:
      return "OK";
    case 400:
      return "Bad Request";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 408:
      return "Request Timeout";
    case 414:
      return "URI Too Long";
    case 431:
      return "Request Header Fields Too Large";
    case 503:
      return "Service Unavailable";
    case 505:
      return "HTTP Version Not Supported";
    default:
      return "Error";
  }
}

std::string response(int status, const std::string& type, const std::string& body, const char* extra = "") {
  std::string s = "HTTP/1.1 " + std::to_string(status) + " " + reason_of(status) + "\r\nContent-Type: " + type +
                  "\r\nContent-Length: " + std::to_string(body.size()) +
                  "\r\nCache-Control: no-cache\r\nConnection: close\r\n" + extra + "\r\n";
  return s + body;
}

std::string error_response(int status, const char* extra = "", const std::string& detail = "") {
  nlohmann::json body = {{"error", reason_of(status)}, {"status", status}};
  if (!detail.empty()) body["detail"] = detail;
  return response(status, "application/json", body.dump() + "\n", extra);
}

bool token_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || std::strchr("!#$%&'*+-.^_`|~", c) != nullptr;
}

// "METHOD SP target SP HTTP/x.y" (RFC 9112 section 3), at most 2 KB; the line ends are not included.
bool valid_request_line(const std::string& line) {
  const std::size_t sp1 = line.find(' '), sp2 = line.rfind(' ');
  if (sp1 == std::string::npos || sp1 == 0 || sp2 == sp1 || sp2 + 1 >= line.size()) return false;
  for (std::size_t i = 0; i < sp1; ++i)
    if (!token_char(line[i])) return false;
  for (std::size_t i = sp1 + 1; i < sp2; ++i)
    if (static_cast<unsigned char>(line[i]) <= 32 || static_cast<unsigned char>(line[i]) >= 127) return false;
  const std::string v = line.substr(sp2 + 1);
  return v.size() == 8 && v.compare(0, 5, "HTTP/") == 0 && std::isdigit(static_cast<unsigned char>(v[5])) &&
         v[6] == '.' && std::isdigit(static_cast<unsigned char>(v[7]));
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// The value of a header (case-insensitive name) in the request head, lower-cased; empty when absent.
std::string header_value(const std::string& head, const std::string& name) {
  std::size_t pos = head.find('\n');
  while (pos != std::string::npos && pos + 1 < head.size()) {
    const std::size_t eol = head.find('\n', pos + 1);
    std::string l = head.substr(pos + 1, (eol == std::string::npos ? head.size() : eol) - pos - 1);
    if (!l.empty() && l.back() == '\r') l.pop_back();
    const std::size_t colon = l.find(':');
    if (colon != std::string::npos && lower(l.substr(0, colon)) == name) {
      std::string v = l.substr(colon + 1);
      const std::size_t a = v.find_first_not_of(" \t"), b = v.find_last_not_of(" \t");
      return a == std::string::npos ? "" : lower(v.substr(a, b - a + 1));
    }
    pos = eol;
  }
  return "";
}

// End of the request head ("\r\n\r\n", or bare "\n\n" from lenient clients), npos while incomplete.
std::size_t head_end(const std::string& in) {
  const std::size_t a = in.find("\r\n\r\n"), b = in.find("\n\n");
  if (a == std::string::npos) return b == std::string::npos ? b : b + 2;
  if (b == std::string::npos || a + 4 <= b + 2) return a + 4;
  return b + 2;
}

std::string content_type(const std::string& path) {
  auto ends = [&](const char* e) {
    const std::size_t n = std::strlen(e);
    return path.size() >= n && path.compare(path.size() - n, n, e) == 0;
  };
  if (ends(".html")) return "text/html; charset=utf-8";
  if (ends(".js") || ends(".mjs")) return "text/javascript; charset=utf-8";
  if (ends(".css")) return "text/css; charset=utf-8";
  if (ends(".json")) return "application/json";
  return "";
}

// A relative path made of safe segments only ([A-Za-z0-9_.-], no "." or ".." segment).
bool safe_relative(const std::string& p) {
  if (p.empty() || p.size() > 512) return false;
  std::size_t start = 0;
  while (start <= p.size()) {
    const std::size_t end = std::min(p.find('/', start), p.size());
    const std::string seg = p.substr(start, end - start);
    if (seg.empty() || seg == "." || seg == "..") return false;
    for (char c : seg)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '-')) return false;
    start = end + 1;
    if (end == p.size()) break;
  }
  return true;
}

bool read_file(const std::string& path, std::string& out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return false;
  std::ostringstream ss;
  ss << f.rdbuf();
  out = ss.str();
  return true;
}

const char base64_chars[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

std::string base64(const std::vector<std::uint8_t>& in) {
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const std::uint32_t v = (in[i] << 16) | (in[i + 1] << 8) | in[i + 2];
    out += base64_chars[(v >> 18) & 63];
    out += base64_chars[(v >> 12) & 63];
    out += base64_chars[(v >> 6) & 63];
    out += base64_chars[v & 63];
  }
  if (i < in.size()) {
    const bool two = i + 1 < in.size();
    const std::uint32_t v = (in[i] << 16) | (two ? in[i + 1] << 8 : 0);
    out += base64_chars[(v >> 18) & 63];
    out += base64_chars[(v >> 12) & 63];
    out += two ? base64_chars[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

}  // namespace

struct net_server::impl {
  net_server_options opt;
  std::string config_text;
  int listen_fd = -1, wake_r = -1, wake_w = -1, port = 0;
  std::thread thread;
  std::atomic<bool> closing{false};
  std::atomic<int> event_clients{0}, stream_clients{0};
  clock_type::time_point close_deadline;
  mutable std::mutex mutex;
  std::vector<std::unique_ptr<client>> clients;      // modified only by the server thread, under mutex
  nlohmann::json retired = nlohmann::json::array();  // stats of closed streaming clients, under mutex
  std::uint64_t retired_dropped = 0, next_id = 1, served = 0;
  bool closed = false;

  void wake() {
    const char b = 1;
    [[maybe_unused]] ssize_t n = ::write(wake_w, &b, 1);
  }

  static std::string request_line(const std::string& in) {
    std::string line = in.substr(0, in.find('\n'));
    if (!line.empty() && line.back() == '\r') line.pop_back();
    return line;
  }

  void route(client& c) {
    const std::string line = request_line(c.in);
    if (!valid_request_line(line))
      return oneshot(c, error_response(400, "", "expected a request line \"METHOD /path HTTP/1.1\""));
    const std::size_t sp1 = line.find(' '), sp2 = line.rfind(' ');
    const std::string method = line.substr(0, sp1);
    std::string target = line.substr(sp1 + 1, sp2 - sp1 - 1);
    if (line.compare(sp2 + 1, 7, "HTTP/1.") != 0) return oneshot(c, error_response(505));
    target = target.substr(0, target.find_first_of("?#"));
    c.path = target;
    if (target.empty() || target[0] != '/')
      return oneshot(c, error_response(400, "", "expected a path beginning with /"));
    // WebSocket is not offered: the page's compact stream is Server-Sent Events (GET /events; docs/viewer.md).
    if (header_value(c.in.substr(0, head_end(c.in)), "upgrade").find("websocket") != std::string::npos)
      return oneshot(c, error_response(400, "",
                                       "WebSocket is not supported; the streams are GET /frames (ndjson) "
                                       "and GET /events (Server-Sent Events)"));
    const bool known = target == "/" || target == "/health" || target == "/config" || target == "/frames" ||
                       target == "/events" || target.rfind("/vendor/three/", 0) == 0 || safe_relative(target.substr(1));
    if (method != "GET") return oneshot(c, error_response(known ? 405 : 404, "Allow: GET\r\n"));
    if (target == "/health") return oneshot(c, response(200, "application/json", "{\"status\":\"ok\"}\n"));
    if (target == "/config") return oneshot(c, response(200, "application/json", config_text));
    if (target == "/frames" || target == "/events") {
      const bool sse = target == "/events";
      const std::string head = std::string("HTTP/1.1 200 OK\r\nContent-Type: ") +
                               (sse ? "text/event-stream" : "application/x-ndjson") +
                               "\r\nTransfer-Encoding: chunked\r\nCache-Control: no-cache\r\n"
                               "X-Accel-Buffering: no\r\nConnection: close\r\n\r\n";
      std::lock_guard<std::mutex> lock(mutex);
      c.kind = sse ? client_kind::sse : client_kind::ndjson;
      // A modest kernel buffer, so a stalled client shows up as dropped frames in its queue within seconds.
      const int sndbuf = 128 * 1024;
      ::setsockopt(c.fd, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
      c.cur = std::make_shared<const std::string>(sse ? head + chunk("retry: 1000\n\n") : head);
      c.off = 0;
      if (sse) event_clients.fetch_add(1);
      stream_clients.fetch_add(1);
      return;
    }
    std::string file;
    if (target == "/")
      file = opt.viewer_dir + "/index.html";
    else if (target.rfind("/vendor/three/", 0) == 0) {
      const std::string rel = target.substr(std::strlen("/vendor/three/"));
      if (!safe_relative(rel)) return oneshot(c, error_response(404));
      file = opt.viewer_dir + "/node_modules/three/" + rel;
    } else if (safe_relative(target.substr(1)) && target.find('/', 1) == std::string::npos &&
               target.find("node_modules") == std::string::npos)
      file = opt.viewer_dir + target;
    else
      return oneshot(c, error_response(404));
    const std::string type = content_type(file);
    std::string body;
    if (type.empty() || !read_file(file, body)) return oneshot(c, error_response(404));
    oneshot(c, response(200, type, body));
  }

  void oneshot(client& c, std::string text) {
    c.kind = client_kind::oneshot;
    c.cur = std::make_shared<const std::string>(std::move(text));
    c.off = 0;
    c.finishing = true;
    c.reply_since = clock_type::now();
  }

  // Returns false when the client is to be closed.
  bool on_readable(client& c) {
    char buf[4096];
    for (int round = 0; round < max_reads_per_round; ++round) {
      const ssize_t n = ::recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
      if (n == 0) {
        // The client is done sending. A reply in flight is still delivered; otherwise (a stream, a lingering
        // close, an incomplete request) there is nothing more to do for it.
        c.read_closed = true;
        return c.kind == client_kind::oneshot && !c.lingering;
      }
      if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
      if (c.kind != client_kind::request) continue;  // streams and replies ignore what clients send
      c.in.append(buf, static_cast<std::size_t>(n));
      // The request line is checked as soon as it is complete, so garbage gets its 400 at once.
      const std::size_t eol = c.in.find('\n');
      const std::size_t line_bytes =
          eol == std::string::npos ? c.in.size() : (eol > 0 && c.in[eol - 1] == '\r' ? eol - 1 : eol);
      if (line_bytes > max_request_line_bytes) {
        // A long target after a method is a URI too long; anything else is not a request line at all.
        const std::size_t sp = c.in.find(' ');
        bool method = sp != std::string::npos && sp > 0 && sp <= 16;
        for (std::size_t i = 0; method && i < sp; ++i) method = token_char(c.in[i]);
        oneshot(c, method ? error_response(414, "", "request line longer than 2048 bytes")
                          : error_response(400, "", "expected a request line \"METHOD /path HTTP/1.1\""));
      } else if (eol != std::string::npos && !valid_request_line(request_line(c.in))) {
        route(c);  // answers 400
      } else if (head_end(c.in) != std::string::npos) {
        route(c);
      } else if (c.in.size() > max_request_bytes) {
        oneshot(c, error_response(431, "", "request head longer than 8192 bytes"));
      }
    }
    return true;
  }

  // Writes what it can; false when the client is to be closed.
  bool on_writable(client& c) {
    for (;;) {
      if (!c.cur || c.off >= c.cur->size()) {
        c.cur.reset();
        c.off = 0;
        if (c.finishing) {
          // All written: send FIN, then read until the client closes (briefly), so that unread request bytes
          // do not turn our close into a reset that could destroy the reply before the client reads it.
          if (c.read_closed) return false;
          ::shutdown(c.fd, SHUT_WR);
          c.lingering = true;
          c.finishing = false;
          c.linger_until = clock_type::now() + std::chrono::seconds(2);
          return true;
        }
        if (c.lingering) return true;
        if (c.kind != client_kind::ndjson && c.kind != client_kind::sse) return true;
        std::lock_guard<std::mutex> lock(mutex);
        if (c.queue.empty()) {
          if (closing.load()) {
            c.cur = std::make_shared<const std::string>("0\r\n\r\n");
            c.finishing = true;
          } else {
            return true;
          }
        } else {
          c.cur = std::move(c.queue.front());
          c.queue.pop_front();
          ++c.sent;
        }
      }
      const ssize_t n = ::send(c.fd, c.cur->data() + c.off, c.cur->size() - c.off, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
      c.off += static_cast<std::size_t>(n);
    }
  }

  bool wants_write(const client& c) {
    if (c.cur) return true;
    if (c.lingering) return false;
    if (c.kind != client_kind::ndjson && c.kind != client_kind::sse) return false;
    std::lock_guard<std::mutex> lock(mutex);
    return !c.queue.empty() || closing.load();
  }

  void drop(std::size_t i) {
    std::lock_guard<std::mutex> lock(mutex);
    client& c = *clients[i];
    if (c.kind == client_kind::ndjson || c.kind == client_kind::sse) {
      // Frames still queued never reach the client: they count as dropped.
      c.dropped += c.queue.size();
      retired.push_back({{"id", c.id}, {"path", c.path}, {"frames_sent", c.sent}, {"dropped_frames", c.dropped}});
      retired_dropped += c.dropped;
      if (c.kind == client_kind::sse) event_clients.fetch_sub(1);
      stream_clients.fetch_sub(1);
    }
    ::close(c.fd);
    clients.erase(clients.begin() + static_cast<std::ptrdiff_t>(i));
  }

  void evict_oldest_idle() {
    std::size_t oldest = clients.size();
    for (std::size_t i = 0; i < clients.size(); ++i)
      if (clients[i]->kind == client_kind::request &&
          (oldest == clients.size() || clients[i]->since < clients[oldest]->since))
        oldest = i;
    if (oldest == clients.size()) return;
    const std::string r = error_response(408, "", "the server needed this idle connection");
    [[maybe_unused]] ssize_t n = ::send(clients[oldest]->fd, r.data(), r.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    drop(oldest);
  }

  void accept_all() {
    for (;;) {
      const int fd = ::accept4(listen_fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) return;
      // Full: the connection that has waited longest without sending a whole request head gives way (an idle
      // client cannot hold the server: /health and the viewer stay answerable under a flood of idle connections).
      // Only when every connection is a stream or a reply in flight is the new one refused with 503.
      if (clients.size() >= max_clients && !closing.load()) evict_oldest_idle();
      if (clients.size() >= max_clients || closing.load()) {
        const std::string r = error_response(503);
        [[maybe_unused]] ssize_t n = ::send(fd, r.data(), r.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        ::close(fd);
        continue;
      }
      auto c = std::make_unique<client>();
      c->fd = fd;
      c->since = clock_type::now();
      std::lock_guard<std::mutex> lock(mutex);
      c->id = next_id++;
      ++served;
      clients.push_back(std::move(c));
    }
  }

  void loop() {
    // SCHED_BATCH: the same share of the CPU, but a wake-up of this thread (a frame published) never preempts
    // the pipeline thread that published it.
    sched_param batch{};
    batch.sched_priority = 0;
    ::pthread_setschedparam(::pthread_self(), SCHED_BATCH, &batch);
    std::vector<pollfd> fds;
    for (;;) {
      const auto now = clock_type::now();
      if (closing.load()) {
        if (clients.empty() || now >= close_deadline) break;
      }
      // Timeouts: half-open requests get a 408; replies the client does not read and lingering closes end.
      for (std::size_t i = clients.size(); i-- > 0;) {
        client& c = *clients[i];
        if (c.kind == client_kind::request &&
            std::chrono::duration<double>(now - c.since).count() > opt.request_timeout_s)
          oneshot(c, error_response(408, "", "the request head did not arrive in time"));
        else if ((c.lingering && now >= c.linger_until) ||
                 (c.kind == client_kind::oneshot && !c.lingering &&
                  std::chrono::duration<double>(now - c.reply_since).count() > opt.reply_timeout_s))
          drop(i);
      }
      fds.clear();
      fds.push_back({listen_fd, POLLIN, 0});
      fds.push_back({wake_r, POLLIN, 0});
      for (const auto& c : clients)
        fds.push_back({c->fd, static_cast<short>((c->read_closed ? 0 : POLLIN) | (wants_write(*c) ? POLLOUT : 0)), 0});
      const int r = ::poll(fds.data(), fds.size(), 100);
      if (r < 0 && errno != EINTR) break;
      if (fds[1].revents & POLLIN) {
        char buf[256];
        while (::read(wake_r, buf, sizeof buf) > 0) {
        }
      }
      // Clients first (indices match fds[2 + i]), then new connections.
      for (std::size_t i = clients.size(); i-- > 0;) {
        const short ev = fds[2 + i].revents;
        client& c = *clients[i];
        bool keep = true;
        if (ev & (POLLERR | POLLNVAL)) keep = false;
        if (keep && !c.read_closed && (ev & (POLLIN | POLLHUP))) keep = on_readable(c);
        if (keep && c.read_closed && (ev & POLLHUP)) keep = false;  // both directions closed
        if (keep && (c.cur || (ev & POLLOUT) || c.kind == client_kind::oneshot)) keep = on_writable(c);
        if (!keep) drop(i);
      }
      if (fds[0].revents & POLLIN) accept_all();
    }
    while (!clients.empty()) drop(clients.size() - 1);
  }
};

net_server::net_server(const net_server_options& opt, nlohmann::json config) : impl_(std::make_unique<impl>()) {
  impl& m = *impl_;
  m.opt = opt;
  m.config_text = config.dump() + "\n";
  m.listen_fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (m.listen_fd < 0) throw runtime_failure(std::string("cannot create a socket: ") + std::strerror(errno));
  const int one = 1;
  ::setsockopt(m.listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(opt.port));
  if (opt.port < 0 || opt.port > 65535 || ::inet_pton(AF_INET, opt.bind_address.c_str(), &addr.sin_addr) != 1) {
    ::close(m.listen_fd);
    throw runtime_failure("cannot serve on " + opt.bind_address + ":" + std::to_string(opt.port) +
                          ": not an IPv4 address and port");
  }
  if (::bind(m.listen_fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || ::listen(m.listen_fd, 64) != 0) {
    const std::string why = std::strerror(errno);
    ::close(m.listen_fd);
    throw runtime_failure("cannot serve on " + opt.bind_address + ":" + std::to_string(opt.port) + ": " + why);
  }
  socklen_t len = sizeof addr;
  ::getsockname(m.listen_fd, reinterpret_cast<sockaddr*>(&addr), &len);
  m.port = ntohs(addr.sin_port);
  int p[2];
  if (::pipe2(p, O_NONBLOCK | O_CLOEXEC) != 0) {
    ::close(m.listen_fd);
    throw runtime_failure("cannot create a pipe");
  }
  m.wake_r = p[0];
  m.wake_w = p[1];
  m.thread = std::thread([&m] { m.loop(); });
}

net_server::~net_server() {
  close();
  ::close(impl_->listen_fd);
  ::close(impl_->wake_r);
  ::close(impl_->wake_w);
}

int net_server::port() const noexcept { return impl_->port; }

bool net_server::has_event_clients() const noexcept { return impl_->event_clients.load() > 0; }

bool net_server::has_stream_clients() const noexcept { return impl_->stream_clients.load() > 0; }

void net_server::publish(const std::string& line, const std::string& event) {
  impl& m = *impl_;
  if (m.closing.load() || m.stream_clients.load() == 0) return;  // nobody to send to: no work, no wake-up
  const auto ndjson = std::make_shared<const std::string>(chunk(line + "\n"));
  const auto sse = event.empty() ? nullptr : std::make_shared<const std::string>(chunk("data: " + event + "\n\n"));
  {
    std::lock_guard<std::mutex> lock(m.mutex);
    for (auto& c : m.clients) {
      const shared_text* item = c->kind == client_kind::ndjson ? &ndjson : c->kind == client_kind::sse ? &sse : nullptr;
      if (!item || !*item) continue;
      if (c->queue.size() >= m.opt.queue_frames) {
        c->queue.pop_front();
        ++c->dropped;
      }
      c->queue.push_back(*item);
    }
  }
  m.wake();
}

void net_server::close() {
  impl& m = *impl_;
  if (m.closed) return;
  m.closed = true;
  m.close_deadline = clock_type::now() + std::chrono::duration_cast<clock_type::duration>(
                                             std::chrono::duration<double>(m.opt.drain_timeout_s));
  m.closing.store(true);
  m.wake();
  if (m.thread.joinable()) m.thread.join();
}

nlohmann::json net_server::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  nlohmann::json clients = impl_->retired;
  std::uint64_t dropped = impl_->retired_dropped;
  for (const auto& c : impl_->clients) {
    if (c->kind != client_kind::ndjson && c->kind != client_kind::sse) continue;
    clients.push_back({{"id", c->id}, {"path", c->path}, {"frames_sent", c->sent}, {"dropped_frames", c->dropped}});
    dropped += c->dropped;
  }
  return {{"clients_served", impl_->served}, {"net_dropped_frames", dropped}, {"clients", clients}};
}

std::uint64_t net_server::dropped_frames() const { return stats()["net_dropped_frames"].get<std::uint64_t>(); }

nlohmann::json viewer_config_json(const settings& s, const sphere_grid& grid, const sector_mapper& sectors) {
  nlohmann::json points = nlohmann::json::array();
  for (const vec3& p : grid.points()) points.push_back({round_to(p.x, 1e-4), round_to(p.y, 1e-4), round_to(p.z, 1e-4)});
  nlohmann::json mics = nlohmann::json::array();
  for (const vec3& p : s.mics_array_frame())
    mics.push_back({round_to(p.x, 1e-4), round_to(p.y, 1e-4), round_to(p.z, 1e-4)});
  return {{"type", "config"},
          {"config_text", to_config_text(s)},
          {"source_file", s.source_file},
          {"sample_rate_hz", s.sample_rate_hz},
          {"hop_s", s.hop_samples / s.sample_rate_hz},
          {"frame_s", s.frame_samples / s.sample_rate_hz},
          {"num_channels", s.num_channels},
          {"grid",
           {{"num_spheres", grid.num_spheres()},
            {"points_per_sphere", grid.points_per_sphere()},
            {"radii_m", grid.radii()},
            {"points", std::move(points)}}},
          {"mics", std::move(mics)},
          {"sectors",
           {{"num_layers", sectors.num_layers()},
            {"num_sectors", sectors.num_sectors()},
            {"num_fields", sectors.num_fields()},
            {"heights_m", sectors.heights()},
            {"field_radii_m", grid.radii()},
            {"layout",
             "values[(layer * num_sectors + sector) * num_fields + field]; sector 0 centred on azimuth 0, "
             "counter-clockwise"}}}};
}

std::string viewer_event_json(const nlohmann::json& frame_line, const pipeline& p) {
  nlohmann::json j = frame_line;
  j.erase("sector_maps");
  const std::vector<float>& e = p.energies().values;
  float vmax = 0.0f;
  for (float v : e) vmax = std::max(vmax, v);
  std::vector<std::uint8_t> q(e.size(), 0);
  if (vmax > 0.0f) {
    const float k = 255.0f / vmax;
    for (std::size_t i = 0; i < e.size(); ++i)
      q[i] = static_cast<std::uint8_t>(std::clamp(std::lround(e[i] * k), 0L, 255L));
  }
  j["energy_max"] = vmax;
  j["energies_q8"] = base64(q);
  const std::vector<float>& sv = p.sectors().values();
  std::vector<std::uint8_t> sq(sv.size());
  for (std::size_t i = 0; i < sv.size(); ++i)
    sq[i] = static_cast<std::uint8_t>(std::clamp(std::lround(sv[i] * 255.0f), 0L, 255L));
  j["sectors_q8"] = base64(sq);
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace earshot
