// SPDX-License-Identifier: MIT
// jack_player: the test client of tests/integration/test_jack.cpp. One process, two JACK clients:
// "player_<pid>" plays a multichannel WAV into ports <to>1..<to>N (e.g. earshot:in_), starting at a chosen JACK
// frame time; "recorder_<pid>" records ports <record-from>1..N (e.g. earshot:out_) and compares what it got,
// sample by sample and at the same frame time, with the played file (or --expect FILE): bit-exact means the same
// bits in the same period. The graph runs player -> earshot -> recorder, so all three see one cycle.
// --align-frame T --align-step H starts playback at a frame time T + k * H (k the smallest that leaves --lead-ms),
// so a client whose capture position 0 is at frame time T sees the file start exactly on a hop.
// --record-port P --record-wav FILE: the recorder also records port P (e.g. earshot:track_1) from the start of
// playback to its end plus --tail-ms, into a mono float WAV at the server's rate (the live separated-stream test).
// Prints one JSON object on stdout: start_frame, align_offset, played, recorded (samples, all channels),
// mismatched, first_mismatch, channels, xruns (seen by the player while it ran), period. Exit 0 when it ran (whatever
// matched), 1 on setup failures or the timeout.
#include <jack/jack.h>
#include <signal.h>
#include <sndfile.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

namespace {

struct state {
  int channels = 0;
  std::int64_t length = 0;                 // samples per channel to play
  std::vector<std::vector<float>> play;    // planar
  std::vector<std::vector<float>> expect;  // planar, what the recorder should see
  std::vector<std::vector<float>> got;     // planar, recorded
  std::vector<std::vector<char>> seen;     // per sample: recorded at all
  jack_client_t* player = nullptr;
  jack_client_t* recorder = nullptr;
  std::vector<jack_port_t*> outs, ins;
  jack_port_t* track_in = nullptr;  // --record-port
  std::vector<float> track;         // what it recorded, from the start of playback
  std::atomic<bool> armed{false};
  std::atomic<std::uint32_t> start{0};
  std::atomic<std::uint32_t> last_frame{0};
  std::atomic<bool> shutdown{false};
};

state g;

std::int64_t offset_of(std::uint32_t frame_time) {
  return static_cast<std::int64_t>(static_cast<std::int32_t>(frame_time - g.start.load(std::memory_order_relaxed)));
}

int play_cb(jack_nframes_t n, void*) {
  const std::uint32_t ft = jack_last_frame_time(g.player);
  const bool armed = g.armed.load(std::memory_order_acquire);
  for (int c = 0; c < g.channels; ++c) {
    auto* out = static_cast<float*>(jack_port_get_buffer(g.outs[static_cast<std::size_t>(c)], n));
    for (jack_nframes_t i = 0; i < n; ++i) {
      const std::int64_t idx = armed ? offset_of(ft + i) : -1;
      out[i] = idx >= 0 && idx < g.length ? g.play[static_cast<std::size_t>(c)][static_cast<std::size_t>(idx)] : 0.0f;
    }
  }
  g.last_frame.store(ft + n, std::memory_order_release);
  return 0;
}

int record_cb(jack_nframes_t n, void*) {
  if (!g.armed.load(std::memory_order_acquire)) return 0;
  const std::uint32_t ft = jack_last_frame_time(g.recorder);
  if (g.track_in != nullptr) {
    const auto* in = static_cast<const float*>(jack_port_get_buffer(g.track_in, n));
    for (jack_nframes_t i = 0; i < n; ++i) {
      const std::int64_t idx = offset_of(ft + i);
      if (idx >= 0 && idx < static_cast<std::int64_t>(g.track.size())) g.track[static_cast<std::size_t>(idx)] = in[i];
    }
  }
  for (int c = 0; c < static_cast<int>(g.ins.size()); ++c) {
    const auto* in = static_cast<const float*>(jack_port_get_buffer(g.ins[static_cast<std::size_t>(c)], n));
    for (jack_nframes_t i = 0; i < n; ++i) {
      const std::int64_t idx = offset_of(ft + i);
      if (idx < 0 || idx >= g.length) continue;
      g.got[static_cast<std::size_t>(c)][static_cast<std::size_t>(idx)] = in[i];
      g.seen[static_cast<std::size_t>(c)][static_cast<std::size_t>(idx)] = 1;
    }
  }
  return 0;
}

void on_shutdown(void*) { g.shutdown.store(true); }
std::atomic<long> xruns{0};
int on_xrun(void*) {
  xruns.fetch_add(1);
  return 0;
}

// SIGINT/SIGTERM: stop early, but close the clients properly (a client that dies unclosed slows jackd's exit).
std::atomic<bool> stop_requested{false};
void on_signal(int) { stop_requested.store(true); }

bool read_wav(const std::string& path, std::vector<std::vector<float>>& planar, int& channels) {
  SF_INFO info{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &info);
  if (f == nullptr) return false;
  std::vector<float> inter(static_cast<std::size_t>(info.frames) * static_cast<std::size_t>(info.channels));
  const sf_count_t got = sf_readf_float(f, inter.data(), info.frames);
  sf_close(f);
  channels = info.channels;
  planar.assign(static_cast<std::size_t>(channels), std::vector<float>(static_cast<std::size_t>(got)));
  for (sf_count_t i = 0; i < got; ++i)
    for (int c = 0; c < channels; ++c)
      planar[static_cast<std::size_t>(c)][static_cast<std::size_t>(i)] =
          inter[static_cast<std::size_t>(i) * static_cast<std::size_t>(channels) + static_cast<std::size_t>(c)];
  return true;
}

jack_client_t* open(const std::string& name, const std::string& server) {
  jack_status_t st{};
  return jack_client_open(name.c_str(), static_cast<jack_options_t>(JackNoStartServer | JackServerName), &st,
                          server.c_str());
}

int fail(const std::string& m) {
  std::fprintf(stderr, "jack_player: %s\n", m.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::string server, play_path, expect_path, to, from, track_port, track_wav;
  long align_frame = -1, align_step = 1, lead_ms = 300, tail_ms = 200;
  double timeout_s = 30;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--server")
      server = v;
    else if (k == "--play")
      play_path = v;
    else if (k == "--expect")
      expect_path = v;
    else if (k == "--to")
      to = v;
    else if (k == "--record-from")
      from = v;
    else if (k == "--record-port")
      track_port = v;
    else if (k == "--record-wav")
      track_wav = v;
    else if (k == "--align-frame")
      align_frame = std::atol(v.c_str());
    else if (k == "--align-step")
      align_step = std::atol(v.c_str());
    else if (k == "--lead-ms")
      lead_ms = std::atol(v.c_str());
    else if (k == "--tail-ms")
      tail_ms = std::atol(v.c_str());
    else if (k == "--timeout-s")
      timeout_s = std::atof(v.c_str());
    else
      return fail("unknown option " + k);
  }
  if (server.empty() || play_path.empty() || to.empty()) return fail("need --server, --play and --to");
  if (!read_wav(play_path, g.play, g.channels)) return fail("cannot read " + play_path);
  g.length = static_cast<std::int64_t>(g.play[0].size());
  if (!expect_path.empty()) {
    int ch = 0;
    if (!read_wav(expect_path, g.expect, ch) || ch != g.channels || g.expect[0].size() != g.play[0].size())
      return fail("cannot read " + expect_path + " (or it does not match the played file)");
  } else {
    g.expect = g.play;
  }
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  const std::string suffix = std::to_string(getpid());
  g.player = open("player_" + suffix, server);
  if (g.player == nullptr) return fail("cannot connect to the JACK server " + server);
  for (int c = 0; c < g.channels; ++c)
    g.outs.push_back(jack_port_register(g.player, ("out_" + std::to_string(c + 1)).c_str(), JACK_DEFAULT_AUDIO_TYPE,
                                        JackPortIsOutput, 0));
  jack_set_process_callback(g.player, play_cb, nullptr);
  jack_set_xrun_callback(g.player, on_xrun, nullptr);
  jack_on_shutdown(g.player, on_shutdown, nullptr);
  if (track_port.empty() != track_wav.empty()) return fail("--record-port and --record-wav go together");
  if (!from.empty() || !track_port.empty()) {
    g.recorder = open("recorder_" + suffix, server);
    if (g.recorder == nullptr) return fail("cannot open the recorder client");
    if (!track_port.empty()) {
      g.track_in = jack_port_register(g.recorder, "track", JACK_DEFAULT_AUDIO_TYPE, JackPortIsInput, 0);
      const long rate = static_cast<long>(jack_get_sample_rate(g.recorder));
      g.track.assign(static_cast<std::size_t>(g.length + tail_ms * rate / 1000), 0.0f);
    }
    for (int c = 0; !from.empty() && c < g.channels; ++c)
      g.ins.push_back(jack_port_register(g.recorder, ("rec_" + std::to_string(c + 1)).c_str(), JACK_DEFAULT_AUDIO_TYPE,
                                         JackPortIsInput, 0));
    g.got.assign(static_cast<std::size_t>(g.channels), std::vector<float>(static_cast<std::size_t>(g.length), 0.0f));
    g.seen.assign(static_cast<std::size_t>(g.channels), std::vector<char>(static_cast<std::size_t>(g.length), 0));
    jack_set_process_callback(g.recorder, record_cb, nullptr);
    jack_on_shutdown(g.recorder, on_shutdown, nullptr);
  }
  if (jack_activate(g.player) != 0 || (g.recorder != nullptr && jack_activate(g.recorder) != 0))
    return fail("cannot activate");
  if (g.track_in != nullptr) {
    const std::string dst = std::string(jack_get_client_name(g.recorder)) + ":track";
    if (jack_connect(g.recorder, track_port.c_str(), dst.c_str()) != 0)
      return fail("cannot connect " + track_port + " -> " + dst);
  }
  for (int c = 0; c < g.channels; ++c) {
    const std::string src = std::string(jack_get_client_name(g.player)) + ":out_" + std::to_string(c + 1);
    const std::string dst = to + std::to_string(c + 1);
    if (jack_connect(g.player, src.c_str(), dst.c_str()) != 0) return fail("cannot connect " + src + " -> " + dst);
    if (!from.empty()) {
      const std::string rsrc = from + std::to_string(c + 1);
      const std::string rdst = std::string(jack_get_client_name(g.recorder)) + ":rec_" + std::to_string(c + 1);
      if (jack_connect(g.recorder, rsrc.c_str(), rdst.c_str()) != 0)
        return fail("cannot connect " + rsrc + " -> " + rdst);
    }
  }
  // Start after every connection exists (the recipe: wait 200 ms), on the alignment grid when asked.
  const jack_nframes_t rate = jack_get_sample_rate(g.player);
  const jack_nframes_t period = jack_get_buffer_size(g.player);
  std::uint32_t start =
      jack_frame_time(g.player) + static_cast<std::uint32_t>(lead_ms * static_cast<long>(rate) / 1000);
  if (align_frame >= 0 && align_step > 0) {
    const auto base = static_cast<std::uint32_t>(align_frame);
    const std::uint32_t since = start - base;
    const std::uint32_t k =
        (since + static_cast<std::uint32_t>(align_step) - 1) / static_cast<std::uint32_t>(align_step);
    start = base + k * static_cast<std::uint32_t>(align_step);
  }
  g.start.store(start, std::memory_order_relaxed);
  g.armed.store(true, std::memory_order_release);
  const std::uint32_t end = start + static_cast<std::uint32_t>(g.length) +
                            static_cast<std::uint32_t>(tail_ms * static_cast<long>(rate) / 1000);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  bool timed_out = false;
  while (static_cast<std::int32_t>(g.last_frame.load(std::memory_order_acquire) - end) < 0) {
    if (g.shutdown.load()) return fail("the JACK server went away");
    if (stop_requested.load()) {
      timed_out = true;
      break;
    }
    if (std::chrono::steady_clock::now() > deadline) {
      timed_out = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (g.recorder != nullptr) {
    jack_deactivate(g.recorder);
    jack_client_close(g.recorder);
  }
  jack_deactivate(g.player);
  jack_client_close(g.player);
  if (timed_out) return fail(stop_requested.load() ? "stopped by a signal" : "timed out");
  if (!track_wav.empty()) {
    SF_INFO info{};
    info.samplerate = static_cast<int>(rate);
    info.channels = 1;
    info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
    SNDFILE* f = sf_open(track_wav.c_str(), SFM_WRITE, &info);
    if (f == nullptr) return fail("cannot write " + track_wav);
    sf_writef_float(f, g.track.data(), static_cast<sf_count_t>(g.track.size()));
    sf_close(f);
  }
  std::int64_t recorded = 0, mismatched = 0, first_mismatch = -1;
  for (std::size_t c = 0; c < g.got.size(); ++c)
    for (std::int64_t i = 0; i < g.length; ++i) {
      const auto u = static_cast<std::size_t>(i);
      if (!g.seen[c][u]) continue;
      ++recorded;
      if (std::memcmp(&g.got[c][u], &g.expect[c][u], sizeof(float)) != 0) {
        ++mismatched;
        if (first_mismatch < 0) first_mismatch = i;
      }
    }
  std::printf(
      "{\"start_frame\":%u,\"align_offset\":%ld,\"played\":%lld,\"recorded\":%lld,\"mismatched\":%lld,"
      "\"first_mismatch\":%lld,\"channels\":%d,\"xruns\":%ld,\"period\":%u}\n",
      start, align_frame >= 0 ? static_cast<long>(start - static_cast<std::uint32_t>(align_frame)) : -1L,
      static_cast<long long>(g.length), static_cast<long long>(recorded), static_cast<long long>(mismatched),
      static_cast<long long>(first_mismatch), g.channels, xruns.load(), period);
  return 0;
}
