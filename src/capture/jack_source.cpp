// SPDX-License-Identifier: MIT
#include "earshot/capture/jack_source.hpp"

#include <jack/jack.h>
#include <pthread.h>
#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>

#include "earshot/core/error.hpp"

namespace earshot {

// --- capture_path --------------------------------------------------------------------------------------------

capture_path::capture_path(const settings& s, double rate_hz, std::size_t ring_frames, int track_ports,
                           std::size_t period_frames)
    : ring_(s.num_channels, ring_frames) {
  if (s.passthrough_filtered)
    filter_ = std::make_unique<iir_bandpass>(s.band_low_hz, s.band_high_hz, rate_hz, s.num_channels);
  if (track_ports > 0) {
    // A slot's queue holds a pre-roll (separate_options::preroll_s, 0.5 s) and some frames; the ring a second.
    const auto queue = static_cast<std::size_t>(1.5 * rate_hz) + 4 * static_cast<std::size_t>(s.frame_samples);
    const std::size_t prime = 2 * static_cast<std::size_t>(s.hop_samples) + period_frames;
    tracks_ = std::make_unique<track_feed>(track_ports, s.hop_samples, queue,
                                           std::max<std::size_t>(static_cast<std::size_t>(rate_hz), 4 * prime), prime);
  }
}

void capture_path::process(const float* const* in, float* const* out, std::size_t frames, std::int64_t position,
                           std::int64_t time_us, float* const* track_out) noexcept {
  if (position < next_position_) position = next_position_;  // never backwards
  if (position > next_position_)
    lost_.store(lost_.load(std::memory_order_relaxed) + static_cast<std::uint64_t>(position - next_position_),
                std::memory_order_relaxed);
  next_position_ = position + static_cast<std::int64_t>(frames);
  ring_.push(in, frames, position, time_us);
  const int n = ring_.num_channels();
  for (int c = 0; c < n; ++c) {
    if (out[c] == nullptr) continue;
    if (filter_)
      filter_->process(c, in[c], out[c], frames);
    else if (out[c] != in[c])
      std::memcpy(out[c], in[c], frames * sizeof(float));
  }
  if (tracks_ && track_out != nullptr) tracks_->render(track_out, frames);
  periods_.fetch_add(1, std::memory_order_relaxed);
}

// --- jack_source ---------------------------------------------------------------------------------------------

namespace {

// JACK prints its own diagnostics to stderr by default; the library never prints, so they are discarded. Every
// failure that matters reaches the caller as an exception or a flag.
void quiet(const char*) {}

void silence_jack() {
  jack_set_error_function(quiet);
  jack_set_info_function(quiet);
}

std::string server_label(const std::string& name) {
  return name.empty() ? std::string("the default JACK server") : "the JACK server '" + name + "'";
}

// Blocks SIGINT/SIGTERM in this thread while in scope, so the threads JACK creates (they inherit the mask) never
// take the signals: they go to the processing thread, whose handler only sets the stop flag.
class block_stop_signals {
 public:
  block_stop_signals() {
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set, &old_);
  }
  ~block_stop_signals() { pthread_sigmask(SIG_SETMASK, &old_, nullptr); }
  block_stop_signals(const block_stop_signals&) = delete;
  block_stop_signals& operator=(const block_stop_signals&) = delete;

 private:
  sigset_t old_;
};

jack_client_t* open_client(const std::string& name, const std::string& server) {
  silence_jack();
  jack_status_t status{};
  jack_client_t* c = nullptr;
  if (server.empty())
    c = jack_client_open(name.c_str(), JackNoStartServer, &status);
  else
    c = jack_client_open(name.c_str(), static_cast<jack_options_t>(JackNoStartServer | JackServerName), &status,
                         server.c_str());
  if (c == nullptr) {
    std::ostringstream m;
    m << "cannot connect to " << server_label(server);
    if (status & JackServerFailed)
      m << ": no such server is running (start jackd first, or name it with --jack-server)";
    else if (status & JackNameNotUnique)
      m << ": the client name '" << name << "' is taken";
    else
      m << " (JACK status 0x" << std::hex << static_cast<unsigned>(status) << ")";
    throw runtime_failure(m.str());
  }
  return c;
}

std::vector<std::string> split_list(const std::string& text) {
  std::vector<std::string> items;
  std::string cur;
  auto flush = [&] {
    const auto b = cur.find_first_not_of(" \t");
    const auto e = cur.find_last_not_of(" \t");
    if (b != std::string::npos) items.push_back(cur.substr(b, e - b + 1));
    cur.clear();
  };
  for (char ch : text) {
    if (ch == ',')
      flush();
    else
      cur.push_back(ch);
  }
  flush();
  return items;
}

std::vector<std::string> take_port_list(const char** ports) {
  std::vector<std::string> v;
  if (ports == nullptr) return v;
  for (const char** p = ports; *p != nullptr; ++p) v.emplace_back(*p);
  jack_free(static_cast<void*>(ports));
  return v;
}

}  // namespace

struct jack_source::impl {
  jack_client_t* client = nullptr;
  std::vector<jack_port_t*> in_ports, out_ports;
  std::vector<const float*> in_bufs;  // filled in each callback
  std::vector<float*> out_bufs;
  std::vector<jack_port_t*> track_ports;  // earshot:track_1 .. track_K
  std::vector<float*> track_bufs;
  std::unique_ptr<capture_path> path;
  std::atomic<bool> gone{false}, started{false};
  std::atomic<std::uint32_t> start_ft{0};
  bool active = false;
  std::int64_t position = 0;  // callback thread only: stream position of the current period
  jack_nframes_t prev_ft = 0;
  double rate = 0;
  std::uint32_t period = 0;
  std::string name;
  std::vector<jack_connection> connections;

  ~impl() {
    if (client == nullptr || gone.load(std::memory_order_acquire)) return;  // after on_shutdown: never close
    if (active) jack_deactivate(client);
    jack_client_close(client);
  }

  // The real-time thread: fetch the buffers, hand them to the capture path, return.
  static int on_process(jack_nframes_t frames, void* arg) {
    auto* m = static_cast<impl*>(arg);
    const auto now = static_cast<std::int64_t>(jack_get_time());
    const std::size_t n = m->in_ports.size();
    for (std::size_t c = 0; c < n; ++c) {
      m->in_bufs[c] = static_cast<const float*>(jack_port_get_buffer(m->in_ports[c], frames));
      m->out_bufs[c] = static_cast<float*>(jack_port_get_buffer(m->out_ports[c], frames));
    }
    for (std::size_t k = 0; k < m->track_ports.size(); ++k)
      m->track_bufs[k] = static_cast<float*>(jack_port_get_buffer(m->track_ports[k], frames));
    // The stream position follows JACK's frame time, so a cycle the server skipped (xrun) is a jump, not a
    // silent splice; the 32-bit frame time wraps, the differences do not.
    const jack_nframes_t ft = jack_last_frame_time(m->client);
    if (!m->started.load(std::memory_order_relaxed)) {
      m->start_ft.store(ft, std::memory_order_relaxed);
      m->started.store(true, std::memory_order_release);
    } else {
      m->position += static_cast<std::int64_t>(static_cast<std::uint32_t>(ft - m->prev_ft));
    }
    m->prev_ft = ft;
    m->path->process(m->in_bufs.data(), m->out_bufs.data(), frames, m->position, now,
                     m->track_ports.empty() ? nullptr : m->track_bufs.data());
    return 0;
  }
  static int on_xrun(void* arg) {
    static_cast<impl*>(arg)->path->count_xrun();
    return 0;
  }
  static void on_shutdown(void* arg) { static_cast<impl*>(arg)->gone.store(true, std::memory_order_release); }
};

jack_source::jack_source(const settings& s, const jack_options& o) : impl_(std::make_unique<impl>()) {
  impl& m = *impl_;
  const block_stop_signals masked;
  m.client = open_client(o.client_name, o.server_name);
  m.name = jack_get_client_name(m.client);
  m.rate = static_cast<double>(jack_get_sample_rate(m.client));
  m.period = jack_get_buffer_size(m.client);
  if (std::abs(m.rate - s.sample_rate_hz) > 1e-6 && !o.resample) {
    std::ostringstream msg;
    msg << server_label(o.server_name) << " runs at " << static_cast<long>(m.rate) << " Hz but the config says "
        << static_cast<long>(s.sample_rate_hz)
        << " Hz; start jackd at that rate (jackd ... -d <driver> -r RATE), change jack.sample_rate, or pass "
           "--resample";
    throw input_error(diagnostic{s.source_file, 0, 0, "jack.sample_rate",
                                 std::to_string(static_cast<long>(s.sample_rate_hz)), msg.str()});
  }
  const auto n = static_cast<std::size_t>(s.num_channels);
  if (s.input_port_names.size() != n || s.output_port_names.size() != n)
    throw input_error(diagnostic{s.source_file, 0, 0, "jack_ports", "",
                                 "one input and one output port name per "
                                 "microphone are needed"});
  if (o.track_ports > 0 && std::abs(m.rate - s.sample_rate_hz) > 1e-6)
    throw input_error(diagnostic{"", 0, 0, "--track-ports", std::to_string(o.track_ports),
                                 "track ports need the server at the config's rate (" +
                                     std::to_string(static_cast<long>(s.sample_rate_hz)) + " Hz, not " +
                                     std::to_string(static_cast<long>(m.rate)) + " Hz); give --track-ports 0"});
  auto register_port = [&](const std::string& port, unsigned long flags) {
    jack_port_t* p = jack_port_register(m.client, port.c_str(), JACK_DEFAULT_AUDIO_TYPE, flags, 0);
    if (p == nullptr) throw runtime_failure("cannot register the JACK port " + port + " of client " + m.name);
    return p;
  };
  for (std::size_t c = 0; c < n; ++c) {
    m.in_ports.push_back(register_port(s.input_port_names[c], JackPortIsInput));
    m.out_ports.push_back(register_port(s.output_port_names[c], JackPortIsOutput));
  }
  for (int k = 1; k <= o.track_ports; ++k)
    m.track_ports.push_back(register_port("track_" + std::to_string(k), JackPortIsOutput));
  m.in_bufs.assign(n, nullptr);
  m.out_bufs.assign(n, nullptr);
  m.track_bufs.assign(m.track_ports.size(), nullptr);
  const double min_frames = std::max({o.ring_seconds * m.rate, 4.0 * s.frame_samples, 4.0 * m.period});
  m.path = std::make_unique<capture_path>(s, m.rate, static_cast<std::size_t>(min_frames), o.track_ports, m.period);
  jack_set_process_callback(m.client, &impl::on_process, &m);
  jack_set_xrun_callback(m.client, &impl::on_xrun, &m);
  jack_on_shutdown(m.client, &impl::on_shutdown, &m);
  if (jack_activate(m.client) != 0) throw runtime_failure("cannot activate the JACK client " + m.name);
  m.active = true;

  if (o.connect.empty()) return;
  // Which ports: a comma list of exact names, or else one pattern.
  std::vector<std::string> sources = split_list(o.connect);
  const bool exact = sources.size() > 1 || (sources.size() == 1 && jack_port_by_name(m.client, sources[0].c_str()));
  if (!exact) {
    const std::string own = m.name + ":";
    std::vector<std::string> matched;
    for (const auto& p :
         take_port_list(jack_get_ports(m.client, o.connect.c_str(), JACK_DEFAULT_AUDIO_TYPE, JackPortIsOutput)))
      if (p.rfind(own, 0) != 0) matched.push_back(p);  // never feed earshot's own outputs back
    if (matched.empty())
      throw input_error(diagnostic{"--connect", 0, 0, "", o.connect,
                                   "no capture port of " + server_label(o.server_name) +
                                       " matches this (neither a port name nor a matching extended regular "
                                       "expression; `earshot ports` lists them)"});
    if (matched.size() > n) matched.resize(n);
    sources = matched;
  } else {
    std::vector<diagnostic> problems;
    if (sources.size() > n)
      problems.push_back(
          diagnostic{"--connect", 0, 0, "", o.connect,
                     std::to_string(sources.size()) + " ports given for " + std::to_string(n) + " inputs"});
    for (const auto& p : sources) {
      jack_port_t* port = jack_port_by_name(m.client, p.c_str());
      if (port == nullptr)
        problems.push_back(diagnostic{
            "--connect", 0, 0, "", p,
            "no such port on " + server_label(o.server_name) + " (`earshot ports` lists the capture ports)"});
      else if ((jack_port_flags(port) & JackPortIsOutput) == 0)
        problems.push_back(diagnostic{"--connect", 0, 0, "", p,
                                      "is an input port; earshot records from output "
                                      "(capture) ports"});
    }
    if (!problems.empty()) throw input_error(std::move(problems));
  }
  for (std::size_t c = 0; c < sources.size(); ++c) {
    const std::string to = m.name + ":" + s.input_port_names[c];
    const int rc = jack_connect(m.client, sources[c].c_str(), to.c_str());
    if (rc != 0 && rc != EEXIST) throw runtime_failure("cannot connect " + sources[c] + " to " + to);
    m.connections.push_back({sources[c], to});
  }
}

jack_source::~jack_source() = default;

capture_path& jack_source::path() noexcept { return *impl_->path; }
double jack_source::sample_rate_hz() const noexcept { return impl_->rate; }
std::uint32_t jack_source::period_frames() const noexcept { return impl_->period; }
const std::string& jack_source::client_name() const noexcept { return impl_->name; }
const std::vector<jack_connection>& jack_source::connections() const noexcept { return impl_->connections; }
bool jack_source::server_gone() const noexcept { return impl_->gone.load(std::memory_order_acquire); }
bool jack_source::started() const noexcept { return impl_->started.load(std::memory_order_acquire); }
std::uint32_t jack_source::start_frame_time() const noexcept { return impl_->start_ft.load(std::memory_order_relaxed); }
std::int64_t jack_source::now_us() const noexcept { return static_cast<std::int64_t>(jack_get_time()); }

void jack_source::stop() noexcept {
  impl& m = *impl_;
  if (!m.active || m.gone.load(std::memory_order_acquire)) return;
  jack_deactivate(m.client);
  m.active = false;
}

std::vector<std::string> list_capture_ports(const std::string& server_name) {
  jack_client_t* c = nullptr;
  {
    const block_stop_signals masked;
    c = open_client("earshot-ports", server_name);
  }
  std::vector<std::string> ports =
      take_port_list(jack_get_ports(c, nullptr, JACK_DEFAULT_AUDIO_TYPE, JackPortIsOutput));
  jack_client_close(c);
  return ports;
}

}  // namespace earshot
