// SPDX-License-Identifier: MIT
// Live capture against a real JACK server (docs/jack.md "Testing with a server"): each test starts its own jackd with
// the dummy backend (no realtime, unique name, 48 kHz, period 512 — not the hop of 2400), runs `earshot run
// --jack`, and plays simulated audio into it with tests/tools/jack_player, which also records earshot's
// pass-through ports. Everything has a deadline; every child process is killed when a test ends.
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sndfile.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <thread>

#include "earshot/filter/iir_bandpass.hpp"
#include "net_support.hpp"
#include "recognise_support.hpp"
#include "support.hpp"

using namespace earshot;
namespace fs = std::filesystem;

#ifdef EARSHOT_JACK_PLAYER

namespace {

using clock_type = std::chrono::steady_clock;

// A child process running `cmd` through /bin/sh (exec'd, so the pid is the program's own).
class child {
 public:
  explicit child(const std::string& cmd) {
    pid_ = fork();
    if (pid_ == 0) {
      setpgid(0, 0);
      execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
  }
  ~child() {  // asked to stop first (so JACK clients close properly), killed if that does not work
    signal(SIGTERM);
    if (wait(3.0) < 0 && running()) {
      ::kill(pid_, SIGKILL);
      int st = 0;
      waitpid(pid_, &st, 0);
    }
  }
  child(const child&) = delete;
  child& operator=(const child&) = delete;

  pid_t pid() const { return pid_; }
  bool running() {
    if (pid_ <= 0 || done_) return false;
    int st = 0;
    if (waitpid(pid_, &st, WNOHANG) == pid_) {
      done_ = true;
      code_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      return false;
    }
    return true;
  }
  void signal(int sig) {
    if (running()) ::kill(pid_, sig);
  }
  /// The exit code (128 + signal when killed), or -1 when it still runs after timeout_s.
  int wait(double timeout_s) {
    const auto deadline = clock_type::now() + std::chrono::duration<double>(timeout_s);
    while (running()) {
      if (clock_type::now() > deadline) return -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return code_;
  }

 private:
  pid_t pid_ = -1;
  bool done_ = false;
  int code_ = -1;
};

// Whether any jackd (not a zombie) runs on this machine.
bool any_jackd_running() {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/proc", ec)) {
    std::ifstream stat(e.path() / "stat");
    std::string text;
    if (!stat || !std::getline(stat, text)) continue;
    const auto open = text.find('('), close = text.rfind(')');
    if (open == std::string::npos || close == std::string::npos || close + 2 >= text.size()) continue;
    if (text.substr(open + 1, close - open - 1) == "jackd" && text[close + 2] != 'Z') return true;
  }
  return false;
}

// A jackd of our own, per the recipe: dummy backend, no realtime, -p 128 ports (small /dev/shm), unique name.
class jack_server {
 public:
  explicit jack_server(int rate = 48000, int period = 512) : rate_(rate), period_(period) {
    static int count = 0;
    name_ = "earshot_t" + std::to_string(getpid()) + "_" + std::to_string(++count);
    setenv("JACK_NO_START_SERVER", "1", 1);
    log_ = fs::temp_directory_path() / (name_ + ".log");
    ready_ = start();
  }
  ~jack_server() {
    if (!stop()) killed_ = true;
    // A jackd that died without unregistering keeps its slot in JACK's server registry in /dev/shm (a few slots
    // for all names): a new jackd of the same name takes the slot over, and its clean exit frees it.
    if (killed_ && start()) stop();
    cleanup();
  }
  jack_server(const jack_server&) = delete;
  jack_server& operator=(const jack_server&) = delete;

  bool ready() const { return ready_; }
  const std::string& name() const { return name_; }
  std::string log() const {
    std::ifstream f(log_);
    return std::string(std::istreambuf_iterator<char>(f), {});
  }
  void kill_now() {
    proc_->signal(SIGKILL);
    proc_->wait(5.0);
    killed_ = true;
  }

 private:
  bool start() {
    proc_ = std::make_unique<child>("jackd --no-realtime -p 128 -n " + name_ + " -d dummy -r " + std::to_string(rate_) +
                                    " -p " + std::to_string(period_) + " -C 6 -P 6 >" + log_.string() + " 2>&1");
    const auto deadline = clock_type::now() + std::chrono::seconds(20);
    while (clock_type::now() < deadline && proc_->running()) {
      if (test::run_command("jack_lsp -s " + name_ + " >/dev/null 2>&1") == 0) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }
  // SIGTERM, and SIGKILL after 5 s; whether it exited cleanly.
  bool stop() {
    if (!proc_->running()) return !killed_;
    proc_->signal(SIGTERM);
    if (proc_->wait(5.0) >= 0) return true;
    proc_->signal(SIGKILL);
    proc_->wait(5.0);
    return false;
  }
  // Leftovers of this server's name in /dev/shm (sockets, semaphores), only when no jackd runs at all.
  void cleanup() {
    std::error_code ec;
    fs::remove(log_, ec);
    if (any_jackd_running()) return;
    for (const auto& e : fs::directory_iterator("/dev/shm", ec)) {
      const std::string f = e.path().filename().string();
      if (f.rfind("jack", 0) == 0 && f.find(name_) != std::string::npos) fs::remove_all(e.path(), ec);
    }
  }

  int rate_, period_;
  std::string name_;
  fs::path log_;
  std::unique_ptr<child> proc_;
  bool ready_ = false, killed_ = false;
};

using test::read_text;

// Every whole line of a JSON Lines file, parsed; `partial` is set when the file does not end with a newline.
std::vector<nlohmann::json> json_lines(const std::string& path, bool* partial = nullptr) {
  const std::string text = read_text(path);
  std::vector<nlohmann::json> lines;
  std::size_t at = 0;
  while (true) {
    const std::size_t nl = text.find('\n', at);
    if (nl == std::string::npos) break;
    lines.push_back(nlohmann::json::parse(text.substr(at, nl - at)));
    at = nl + 1;
  }
  if (partial) *partial = at != text.size();
  return lines;
}

std::vector<nlohmann::json> of_type(const std::vector<nlohmann::json>& lines, const std::string& type) {
  std::vector<nlohmann::json> v;
  for (const auto& l : lines)
    if (l.value("type", "") == type) v.push_back(l);
  return v;
}

// Waits until `path` holds at least `frames` frame lines and a stats line; returns that stats line (null on
// timeout).
nlohmann::json wait_for_output(const std::string& path, std::size_t frames, double timeout_s, child& proc) {
  const auto deadline = clock_type::now() + std::chrono::duration<double>(timeout_s);
  while (clock_type::now() < deadline && proc.running()) {
    const auto lines = json_lines(path);
    const auto stats = of_type(lines, "stats");
    if (!stats.empty() && of_type(lines, "frame").size() >= frames) return stats.front();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return nullptr;
}

const std::string roman = test::source_path("configs/roman.conf");

// The test audio: white noise from a source that jumps every second (so a frame offset is measurable),
// simulated once per test program and length.
const std::string& scene_audio(int seconds = 4) {
  static std::map<int, std::string> made;
  if (const auto it = made.find(seconds); it != made.end()) return it->second;
  const std::string dir = test::temp_dir("jack-audio-" + std::to_string(seconds));
  const std::vector<vec3> positions = {{45, 10, 1.5}, {150, 0, 2.0}, {-100, 20, 1.0}, {-30, -10, 2.0}};
  test::write_file(
      dir + "/scene.scene",
      test::hopping_scene("white", std::vector<vec3>(positions.begin(), positions.begin() + seconds), 1.0, 30.0, 3));
  std::string out;
  const int rc = test::run_command(test::earshot_cmd() + " simulate --config " + roman + " --scene " + dir +
                                       "/scene.scene --output " + dir + "/in.wav --truth " + dir + "/truth.json 2>&1",
                                   &out);
  if (rc != 0) throw std::runtime_error("simulate failed: " + out);
  return made[seconds] = dir + "/in.wav";
}

// The command line of a live run writing dir/live.jsonl and dir/err.txt (removed first, so a wait sees only this
// run's lines); `extra` may name another --config.
std::string earshot_jack(const jack_server& srv, const std::string& dir, const std::string& extra = "",
                         const std::string& env = "") {
  std::error_code ec;
  fs::remove(dir + "/live.jsonl", ec);
  fs::remove(dir + "/err.txt", ec);
  const std::string config = extra.find("--config") == std::string::npos ? "--config " + roman + " " : "";
  return "env " + env + " " + test::earshot_cmd() + " run " + config + "--jack --jack-server " + srv.name() + " " +
         extra + " --output " + dir + "/live.jsonl 2>" + dir + "/err.txt";
}

// Runs the player to the end; returns its JSON summary (null when it failed).
nlohmann::json play(const jack_server& srv, const std::string& wav, const std::string& args,
                    std::string* raw = nullptr) {
  std::string out;
  const int rc = test::run_command("timeout 60 " + std::string(EARSHOT_JACK_PLAYER) + " --server " + srv.name() +
                                       " --play " + wav + " --to earshot:in_ --timeout-s 40 " + args + " 2>&1",
                                   &out);
  if (raw) *raw = out;
  if (rc != 0) return nullptr;
  return nlohmann::json::parse(out.substr(out.find('{')));
}

// Final checks every run's output must pass: whole lines only, frames then a final stats line then an end line,
// captured = processed + dropped with nothing left in the ring.
void expect_whole_output(const std::string& path, const std::string& reason) {
  bool partial = true;
  std::vector<nlohmann::json> lines;
  ASSERT_NO_THROW(lines = json_lines(path, &partial)) << "a line is not valid JSON";
  EXPECT_FALSE(partial) << "the output ends inside a line";
  ASSERT_GE(lines.size(), 2u);
  const auto& end = lines.back();
  const auto& stats = lines[lines.size() - 2];
  EXPECT_EQ(end["type"], "end");
  EXPECT_EQ(end["reason"], reason);
  EXPECT_EQ(end["frames"].get<std::size_t>(), of_type(lines, "frame").size());
  EXPECT_EQ(stats["type"], "stats");
  EXPECT_EQ(stats["final"], true);
  EXPECT_EQ(stats["captured_samples"].get<std::int64_t>(),
            stats["processed_samples"].get<std::int64_t>() + stats["dropped_samples"].get<std::int64_t>());
  EXPECT_EQ(stats["buffered_samples"], 0);
}

bool same_point(const nlohmann::json& a, const nlohmann::json& b) {
  return a["x"] == b["x"] && a["y"] == b["y"] && a["z"] == b["z"];
}

void write_wav(const std::string& path, const std::vector<std::vector<float>>& planar, int rate) {
  SF_INFO info{};
  info.samplerate = rate;
  info.channels = static_cast<int>(planar.size());
  info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  ASSERT_NE(f, nullptr);
  std::vector<float> inter(planar.size() * planar[0].size());
  for (std::size_t i = 0; i < planar[0].size(); ++i)
    for (std::size_t c = 0; c < planar.size(); ++c) inter[i * planar.size() + c] = planar[c][i];
  sf_writef_float(f, inter.data(), static_cast<sf_count_t>(planar[0].size()));
  sf_close(f);
}

std::vector<std::vector<float>> read_wav(const std::string& path) {
  SF_INFO info{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &info);
  if (f == nullptr) return {};
  std::vector<float> inter(static_cast<std::size_t>(info.frames * info.channels));
  sf_readf_float(f, inter.data(), info.frames);
  sf_close(f);
  std::vector<std::vector<float>> planar(static_cast<std::size_t>(info.channels),
                                         std::vector<float>(static_cast<std::size_t>(info.frames)));
  for (std::size_t i = 0; i < planar[0].size(); ++i)
    for (std::size_t c = 0; c < planar.size(); ++c) planar[c][i] = inter[i * planar.size() + c];
  return planar;
}

}  // namespace

// The live run sees the same audio as a file run and must find the same peak grid point. The player starts the
// file on earshot's hop grid (earshot reports the JACK frame time of its capture position 0), so live frame
// k + j holds exactly the samples of file frame j; the test also measures the offset k from the peaks alone.
// Noise reduction is off here: it carries state from frame to frame (noise estimates), and the live run sees k
// frames of silence before the file's first, so its frames could not equal the file run's exactly.
TEST(jack, live_frames_agree_with_the_file_run) {
  const jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-agree");
  const std::string wav = scene_audio();
  const std::string plain = test::config_with_noise_reduction(dir, "roman.conf", false);
  child earshot(earshot_jack(srv, dir, "--config " + plain));
  const nlohmann::json first = wait_for_output(dir + "/live.jsonl", 0, 30.0, earshot);
  ASSERT_FALSE(first.is_null()) << read_text(dir + "/err.txt");
  EXPECT_EQ(first["server_sample_rate"], 48000);
  EXPECT_EQ(first["period_frames"], 512);
  const nlohmann::json p =
      play(srv, wav,
           "--align-frame " + std::to_string(first["start_frame_time"].get<std::uint32_t>()) + " --align-step 2400");
  ASSERT_FALSE(p.is_null());
  earshot.signal(SIGINT);
  ASSERT_EQ(earshot.wait(20.0), 0) << read_text(dir + "/err.txt");
  expect_whole_output(dir + "/live.jsonl", "interrupted");
  const auto final_stats = of_type(json_lines(dir + "/live.jsonl"), "stats").back();
  std::printf("[ jack     ] latency p50 %.2f ms, p99 %.2f ms, max %.2f ms over %lld frames; %lld xruns, %lld dropped\n",
              final_stats["latency_ms_p50"].get<double>(), final_stats["latency_ms_p99"].get<double>(),
              final_stats["latency_ms_max"].get<double>(),
              static_cast<long long>(final_stats["frames"].get<std::int64_t>()),
              static_cast<long long>(final_stats["xruns"].get<std::int64_t>()),
              static_cast<long long>(final_stats["dropped_samples"].get<std::int64_t>()));

  ASSERT_EQ(test::run_command(test::earshot_cmd() + " run --config " + plain + " --input " + wav + " --output " + dir +
                              "/file.jsonl --no-progress"),
            0);
  std::vector<nlohmann::json> file;
  for (const auto& f : of_type(json_lines(dir + "/file.jsonl"), "frame"))
    if (!f.value("padded", false)) file.push_back(f);
  // Live frames by hop index: an xrun of the (non-realtime, shared) server loses periods, and the frames that
  // would hold them are skipped, not spliced, so the others stay on the grid.
  std::map<std::int64_t, nlohmann::json> live;
  std::int64_t gaps = 0;
  for (const auto& l : of_type(json_lines(dir + "/live.jsonl"), "frame")) {
    live[l["frame"].get<std::int64_t>()] = l;
    if (l.value("gap", false)) ++gaps;
  }
  ASSERT_GT(file.size(), 70u);
  ASSERT_FALSE(live.empty());
  const std::int64_t predicted = p["align_offset"].get<std::int64_t>() / 2400;
  // Measure the offset: the one that makes the most peaks agree (a missing live frame counts as disagreeing).
  std::int64_t best = -1;
  std::size_t best_agree = 0;
  for (std::int64_t off = 0; off <= live.rbegin()->first; ++off) {
    std::size_t agree = 0;
    for (std::size_t j = 0; j < file.size(); ++j) {
      const auto it = live.find(off + static_cast<std::int64_t>(j));
      if (it != live.end() && same_point(it->second["peak"], file[j]["peak"])) ++agree;
    }
    if (agree > best_agree) {
      best_agree = agree;
      best = off;
    }
  }
  // The frames an xrun of the shared, non-realtime server made the live run skip cannot agree; they are bounded by
  // what the run reports lost (a frame of 4096 samples at a 2400 hop is skipped when any of its samples is
  // missing: at most lost / hop + 3 frames per gap), and the frames that remain must agree.
  std::size_t present = 0;
  for (std::size_t j = 0; j < file.size(); ++j) present += live.count(best + static_cast<std::int64_t>(j));
  const auto lost =
      final_stats.value("lost_samples", std::int64_t{0}) + final_stats.value("dropped_samples", std::int64_t{0});
  const double share = present > 0 ? static_cast<double>(best_agree) / static_cast<double>(present) : 0.0;
  std::printf(
      "[ jack     ] offset measured %lld (predicted %lld), peaks agree in %zu of %zu live frames (%.1f%%; %zu file "
      "frames), %lld gaps, %lld samples lost\n",
      static_cast<long long>(best), static_cast<long long>(predicted), best_agree, present, 100 * share, file.size(),
      static_cast<long long>(gaps), static_cast<long long>(lost));
  EXPECT_GE(static_cast<double>(present),
            static_cast<double>(file.size()) - static_cast<double>(lost) / 2400.0 - 3.0 * static_cast<double>(gaps));
  EXPECT_GE(share, 0.95);
  EXPECT_EQ(best, predicted);
  // Aligned exactly, frame k + j holds the samples of file frame j: t differs by the constant k * hop.
  for (std::size_t j = 0; j < file.size(); ++j) {
    const auto it = live.find(best + static_cast<std::int64_t>(j));
    if (it != live.end()) {
      EXPECT_NEAR(it->second["t"].get<double>() - file[j]["t"].get<double>(), 0.05 * static_cast<double>(best), 1e-3);
    }
  }
}

// Checks a recording of the pass-through: bit-exact and complete. Only if the server reported xruns while the
// player ran (the non-realtime dummy server on a loaded machine), JACK may skip a cycle or run one without the
// player's fresh output: then at most two periods per xrun may be missing or differ, plus, for a filtered
// pass-through, `settle` samples per channel after each: the filter's state saw the splice, so its output differs
// from the offline filter's until that difference has decayed below float resolution.
void expect_recording_matches(const nlohmann::json& p, std::int64_t settle = 0) {
  const std::int64_t expected = 6 * p["played"].get<std::int64_t>();
  const std::int64_t missing = expected - p["recorded"].get<std::int64_t>();
  const std::int64_t wrong = p["mismatched"].get<std::int64_t>();
  const std::int64_t xruns = p["xruns"].get<std::int64_t>();
  if (xruns == 0) {
    EXPECT_EQ(missing, 0);
    EXPECT_EQ(wrong, 0) << "first mismatch at sample " << p["first_mismatch"];
  } else {
    std::printf("[ jack     ] %lld xruns during playback: %lld samples missing, %lld differ\n",
                static_cast<long long>(xruns), static_cast<long long>(missing), static_cast<long long>(wrong));
    EXPECT_LE(missing + wrong, xruns * 6 * (2 * p["period"].get<std::int64_t>() + settle));
  }
}

// The pass-through ports carry the very samples that arrived, in the same period: the player's recorder client
// (downstream of earshot in the graph) compares them bit for bit at the same frame time.
TEST(jack, passthrough_ports_are_bit_exact) {
  const jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-bitexact");
  child earshot(earshot_jack(srv, dir));
  ASSERT_FALSE(wait_for_output(dir + "/live.jsonl", 0, 30.0, earshot).is_null()) << read_text(dir + "/err.txt");
  std::string raw;
  const nlohmann::json p = play(srv, scene_audio(2), "--record-from earshot:out_", &raw);
  ASSERT_FALSE(p.is_null()) << raw;
  expect_recording_matches(p);
  earshot.signal(SIGTERM);
  EXPECT_EQ(earshot.wait(20.0), 0);
  expect_whole_output(dir + "/live.jsonl", "interrupted");
}

// With jack_ports.passthrough: filtered, the output ports carry the band-passed input: exactly what the same IIR
// band-pass gives offline (its output does not depend on the block sizes).
TEST(jack, filtered_passthrough_equals_the_band_pass) {
  const jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-filtered");
  std::string conf = read_text(roman);
  const auto at = conf.find("passthrough: raw");
  ASSERT_NE(at, std::string::npos);
  conf.replace(at, 16, "passthrough: filtered");
  test::write_file(dir + "/filtered.conf", conf);
  const settings s = load_settings(dir + "/filtered.conf");
  ASSERT_TRUE(s.passthrough_filtered);
  auto planar = read_wav(scene_audio(2));
  ASSERT_EQ(planar.size(), 6u);
  iir_bandpass bp(s.band_low_hz, s.band_high_hz, s.sample_rate_hz, 6);
  for (std::size_t c = 0; c < 6; ++c)
    bp.process(static_cast<int>(c), planar[c].data(), planar[c].data(), planar[c].size());
  write_wav(dir + "/expect.wav", planar, 48000);

  child earshot(earshot_jack(srv, dir, "--config " + dir + "/filtered.conf"));
  ASSERT_FALSE(wait_for_output(dir + "/live.jsonl", 0, 30.0, earshot).is_null()) << read_text(dir + "/err.txt");
  std::string raw;
  const nlohmann::json p =
      play(srv, scene_audio(2), "--record-from earshot:out_ --expect " + dir + "/expect.wav", &raw);
  ASSERT_FALSE(p.is_null()) << raw;
  // After a skipped cycle: 20 time constants of the band-pass's slowest pole (the 4th-order Butterworth
  // high-pass's, decaying at 2 pi f sin(pi/8); 83 ms at 100 Hz).
  const double slowest_hz = s.band_low_hz > 0 ? s.band_low_hz : s.band_high_hz;
  const auto settle = static_cast<std::int64_t>(std::ceil(20.0 * 48000 / (2 * M_PI * slowest_hz * std::sin(M_PI / 8))));
  expect_recording_matches(p, settle);
  earshot.signal(SIGINT);
  EXPECT_EQ(earshot.wait(20.0), 0);
}

// SIGINT in the middle of playback: exit 0, the output is whole lines, the last one the end line.
// The separated stream of a talker on earshot:track_1 (docs/jack.md "Track ports"; issue 17, section 2): an
// espeak-ng command said in a room (RT60 0.3 s) is played into earshot's inputs, jack_player records track_1, and
// pocketsphinx must recognise the command from that recording; the frame lines give the talker's track slot 1 for
// its whole life, no two tracks one slot, and the stats count the ports and their underruns.
TEST(jack, track_port_carries_a_recognisable_voice) {
  test::require_tools();
  if (HasFatalFailure()) return;
  const jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-track-port");
  const test::room_case c{"live", 0.3, 51, {{"open the door", "en-us", 40, 1.5, 0.4}}, false, 2.5};
  test::write_file(dir + "/scene.scene", test::room_scene(c));
  ASSERT_EQ(test::run_command(test::earshot_cmd() + " simulate --config " + roman + " --scene " + dir +
                              "/scene.scene --output " + dir + "/in.wav --truth " + dir + "/truth.json 2>&1"),
            0);
  child earshot(earshot_jack(srv, dir, "--track-ports 2"));
  const nlohmann::json first = wait_for_output(dir + "/live.jsonl", 0, 30.0, earshot);
  ASSERT_FALSE(first.is_null()) << read_text(dir + "/err.txt");
  EXPECT_EQ(first["track_ports"], 2);
  ASSERT_EQ(test::run_command("jack_lsp -s " + srv.name() + " | grep -c '^earshot:track_[12]$' | grep -qx 2"), 0)
      << "earshot:track_1 and track_2 are not on the server";
  // The slot plays behind the input by the pre-roll (0.5 s) and a few hops: 1.5 s of tail.
  std::string raw;
  const nlohmann::json p = play(
      srv, dir + "/in.wav", "--record-port earshot:track_1 --record-wav " + dir + "/track_1.wav --tail-ms 1500", &raw);
  ASSERT_FALSE(p.is_null()) << raw;
  earshot.signal(SIGINT);
  ASSERT_EQ(earshot.wait(20.0), 0) << read_text(dir + "/err.txt");
  expect_whole_output(dir + "/live.jsonl", "interrupted");

  const auto lines = json_lines(dir + "/live.jsonl");
  std::map<std::int64_t, int> slot_of;  // track id -> its slot
  std::int64_t talker = 0, with_slot = 0;
  for (const auto& f : of_type(lines, "frame")) {
    std::map<int, std::int64_t> used;
    for (const auto& t : f["tracks"]) {
      if (!t.contains("slot")) continue;
      ++with_slot;
      const int slot = t["slot"].get<int>();
      const auto id = t["id"].get<std::int64_t>();
      EXPECT_TRUE(slot == 1 || slot == 2) << t.dump();
      EXPECT_EQ(used.count(slot), 0u) << "two tracks in slot " << slot << ": " << f.dump();
      used[slot] = id;
      if (slot_of.count(id) == 0) slot_of[id] = slot;
      EXPECT_EQ(slot_of[id], slot) << "track " << id << " changed its slot";
      double d = std::fmod(std::abs(t["azimuth"].get<double>() - 40.0), 360.0);
      if (d > 180.0) d = 360.0 - d;
      if (d < 20.0 && talker == 0) talker = id;
    }
  }
  ASSERT_NE(talker, 0) << "no track near the talker's direction had a slot";
  EXPECT_EQ(slot_of[talker], 1) << "the first track should take slot 1";
  const auto stats = of_type(lines, "stats").back();
  const auto underrun = stats["track_underrun_samples"].get<std::int64_t>();
  std::printf("[ jack     ] track ports: %lld frame tracks with a slot, %lld underrun samples, %lld dropped\n",
              static_cast<long long>(with_slot), static_cast<long long>(underrun),
              static_cast<long long>(stats["track_dropped_samples"].get<std::int64_t>()));
  EXPECT_LT(underrun, p["played"].get<std::int64_t>() / 5) << "the track port ran dry for much of the run";

  test::to_16k(dir + "/track_1.wav", 1, dir + "/track_1_16k.wav");
  const std::string heard = test::recognise(dir, dir + "/track_1_16k.wav");
  std::printf("[ jack     ] earshot:track_1 recognised as \"%s\"\n", heard.c_str());
  EXPECT_EQ(heard, "open the door");
}

TEST(jack, sigint_mid_run_ends_cleanly) {
  const jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-sigint");
  child earshot(earshot_jack(srv, dir));
  ASSERT_FALSE(wait_for_output(dir + "/live.jsonl", 0, 30.0, earshot).is_null()) << read_text(dir + "/err.txt");
  child player(std::string(EARSHOT_JACK_PLAYER) + " --server " + srv.name() + " --play " + scene_audio() +
               " --to earshot:in_ --timeout-s 30 >/dev/null 2>&1");
  ASSERT_FALSE(wait_for_output(dir + "/live.jsonl", 25, 20.0, earshot).is_null());
  earshot.signal(SIGINT);
  EXPECT_EQ(earshot.wait(20.0), 0) << read_text(dir + "/err.txt");
  expect_whole_output(dir + "/live.jsonl", "interrupted");
  EXPECT_EQ(read_text(dir + "/err.txt").find("failure"), std::string::npos) << read_text(dir + "/err.txt");
}

// The server killed mid-run: exit 1, a clear message, the output whole and ending with stats and end lines that
// say why.
TEST(jack, server_killed_mid_run_exits_1_with_output_intact) {
  jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-kill");
  child earshot(earshot_jack(srv, dir));
  ASSERT_FALSE(wait_for_output(dir + "/live.jsonl", 10, 30.0, earshot).is_null()) << read_text(dir + "/err.txt");
  srv.kill_now();
  EXPECT_EQ(earshot.wait(20.0), 1);
  const std::string err = read_text(dir + "/err.txt");
  EXPECT_NE(err.find("JACK server"), std::string::npos) << err;
  EXPECT_NE(err.find("went away"), std::string::npos) << err;
  expect_whole_output(dir + "/live.jsonl", "server_shutdown");
  EXPECT_GE(of_type(json_lines(dir + "/live.jsonl"), "frame").size(), 10u);
}

// A processing thread slowed far below real time (the test hook): the ring drops samples, the drops are counted
// and flagged on the next frame, captured = processed + dropped, and the callback keeps JACK's pace throughout.
TEST(jack, slow_processing_drops_samples_at_the_ring) {
  const jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-slow");
  child earshot(earshot_jack(srv, dir, "", "EARSHOT_TEST_SLOW_MS=400"));
  ASSERT_FALSE(wait_for_output(dir + "/live.jsonl", 0, 30.0, earshot).is_null()) << read_text(dir + "/err.txt");
  // The ring holds 65536 samples (1.37 s); consuming 2400 samples per 0.4 s it overflows after about 1.6 s.
  const auto deadline = clock_type::now() + std::chrono::seconds(20);
  while (clock_type::now() < deadline && earshot.running()) {
    const auto stats = of_type(json_lines(dir + "/live.jsonl"), "stats");
    if (!stats.empty() && stats.back()["dropped_samples"].get<std::int64_t>() > 0 &&
        of_type(json_lines(dir + "/live.jsonl"), "frame").size() > 8)
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  earshot.signal(SIGINT);
  EXPECT_EQ(earshot.wait(20.0), 0) << read_text(dir + "/err.txt");
  expect_whole_output(dir + "/live.jsonl", "interrupted");
  const auto lines = json_lines(dir + "/live.jsonl");
  const auto stats = of_type(lines, "stats");
  const auto frames = of_type(lines, "frame");
  const auto& last = stats.back();
  const auto dropped = last["dropped_samples"].get<std::int64_t>();
  std::printf("[ jack     ] captured %lld, processed %lld, dropped %lld samples, %lld gap frames, %lld xruns\n",
              static_cast<long long>(last["captured_samples"].get<std::int64_t>()),
              static_cast<long long>(last["processed_samples"].get<std::int64_t>()), static_cast<long long>(dropped),
              static_cast<long long>(last["gap_frames"].get<std::int64_t>()),
              static_cast<long long>(last["xruns"].get<std::int64_t>()));
  EXPECT_GT(dropped, 0);
  EXPECT_EQ(dropped % 512, 0) << "whole periods are dropped";
  // Flagged on the next frame: frames before the first drop have no gap, some frame after it has.
  std::size_t first_gap = frames.size();
  for (std::size_t i = 0; i < frames.size(); ++i)
    if (frames[i].value("gap", false)) {
      first_gap = i;
      break;
    }
  ASSERT_LT(first_gap, frames.size()) << "no frame is flagged as a gap";
  EXPECT_GT(first_gap, 0u);
  EXPECT_GE(last["gap_frames"].get<std::int64_t>(), 1);
  // After a gap the frames skip the hops whose samples were lost, and stay on the hop grid.
  EXPECT_GT(frames[first_gap]["frame"].get<std::int64_t>() - frames[first_gap - 1]["frame"].get<std::int64_t>(), 1);
  for (const auto& f : frames)
    EXPECT_NEAR(f["t"].get<double>(), 0.05 * f["frame"].get<double>() + 4096 / 2.0 / 48000, 1e-3);
  // The callback never waited for the slow consumer: every period was captured, at JACK's pace.
  for (const auto& s : stats) {  // mid-run the two counters are read a moment apart: one period may separate them
    EXPECT_NEAR(s["captured_samples"].get<double>(), s["periods"].get<double>() * 512, s["final"] == true ? 0 : 512);
    EXPECT_EQ(s["captured_samples"].get<std::int64_t>(), s["processed_samples"].get<std::int64_t>() +
                                                             s["dropped_samples"].get<std::int64_t>() +
                                                             s["buffered_samples"].get<std::int64_t>());
  }
  const auto& mid = stats[stats.size() - 2];  // the last stats line written while capturing
  EXPECT_GT(mid["audio_seconds"].get<double>(), 0.7 * mid["wall_seconds"].get<double>() - 0.1);
}

// A server at another rate: a clear error and exit 2; with --resample it runs, and a period of 1024 works too.
TEST(jack, other_server_rate_needs_resample) {
  const jack_server srv(44100, 1024);
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-rate");
  {
    child earshot(earshot_jack(srv, dir));
    EXPECT_EQ(earshot.wait(30.0), 2);
    const std::string err = read_text(dir + "/err.txt");
    EXPECT_NE(err.find("44100"), std::string::npos) << err;
    EXPECT_NE(err.find("--resample"), std::string::npos) << err;
  }
  {  // the track ports play at the config's rate: not with another server rate
    child earshot(earshot_jack(srv, dir, "--resample --track-ports 1"));
    EXPECT_EQ(earshot.wait(30.0), 2);
    const std::string err = read_text(dir + "/err.txt");
    EXPECT_NE(err.find("--track-ports"), std::string::npos) << err;
    EXPECT_NE(err.find("44100"), std::string::npos) << err;
  }
  child earshot(earshot_jack(srv, dir, "--resample"));
  const nlohmann::json first = wait_for_output(dir + "/live.jsonl", 0, 30.0, earshot);
  ASSERT_FALSE(first.is_null()) << read_text(dir + "/err.txt");
  EXPECT_EQ(first["server_sample_rate"], 44100);
  EXPECT_EQ(first["period_frames"], 1024);
  ASSERT_FALSE(wait_for_output(dir + "/live.jsonl", 20, 20.0, earshot).is_null());
  earshot.signal(SIGINT);
  EXPECT_EQ(earshot.wait(20.0), 0);
  expect_whole_output(dir + "/live.jsonl", "interrupted");
  const auto frames = of_type(json_lines(dir + "/live.jsonl"), "frame");
  // Frames at the config's rate: one every 2400 samples at 48 kHz, i.e. t advances 0.05 s per frame.
  ASSERT_GE(frames.size(), 20u);
  EXPECT_NEAR(frames[10]["t"].get<double>() - frames[9]["t"].get<double>(), 0.05, 1e-3);
}

namespace {

// A streaming HTTP client with a thread of its own: sends `GET path`, then reads everything until the server
// closes the connection (or the client is destroyed).
class stream_client {
 public:
  stream_client(int port, const std::string& path) : fd_(net_test::connect_to(port)) {
    if (fd_ < 0) return;
    net_test::send_all(fd_, "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
    thread_ = std::thread([this] { loop(); });
  }
  ~stream_client() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    if (fd_ >= 0) ::close(fd_);
  }
  stream_client(const stream_client&) = delete;
  stream_client& operator=(const stream_client&) = delete;

  bool connected() const { return fd_ >= 0; }
  /// The response head has arrived whole.
  bool has_head() const { return raw().find("\r\n\r\n") != std::string::npos; }
  /// The server closed the connection.
  bool ended() const { return ended_.load(); }
  std::string headers() const {
    const std::string r = raw();
    return r.substr(0, r.find("\r\n\r\n"));
  }
  /// The chunks of the chunked body received so far (only whole ones); `complete` once the last (empty) chunk
  /// arrived.
  std::vector<std::string> chunks(bool* complete = nullptr) const {
    const std::string r = raw();
    std::vector<std::string> out;
    if (complete) *complete = false;
    std::size_t pos = r.find("\r\n\r\n");
    if (pos == std::string::npos) return out;
    pos += 4;
    while (pos < r.size()) {
      const std::size_t eol = r.find("\r\n", pos);
      if (eol == std::string::npos) break;
      const std::size_t n = std::stoul(r.substr(pos, eol - pos), nullptr, 16);
      if (n == 0) {
        if (complete) *complete = r.compare(eol, 4, "\r\n\r\n") == 0;
        break;
      }
      if (eol + 2 + n + 2 > r.size()) break;
      out.push_back(r.substr(eol + 2, n));
      pos = eol + 2 + n + 2;
    }
    return out;
  }

 private:
  std::string raw() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return raw_;
  }
  void loop() {
    char buf[65536];
    while (!stop_.load()) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) break;
      std::lock_guard<std::mutex> lock(mutex_);
      raw_.append(buf, static_cast<std::size_t>(n));
    }
    ended_.store(true);
  }

  int fd_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, ended_{false};
  mutable std::mutex mutex_;
  std::string raw_;
};

// The /frames stream's lines: every chunk must be exactly one whole line (a JSON object and its newline).
std::vector<nlohmann::json> streamed_lines(const stream_client& c, bool* complete = nullptr) {
  std::vector<nlohmann::json> v;
  for (const auto& ch : c.chunks(complete)) {
    EXPECT_TRUE(!ch.empty() && ch.back() == '\n' && ch.find('\n') == ch.size() - 1) << "not one whole line: " << ch;
    v.push_back(nlohmann::json::parse(ch));  // throws (and fails the test) on a broken line
  }
  return v;
}

// `earshot run --jack --serve PORT` on a free port (a new one if another process took it meanwhile), with
// --sector-maps so the stream's lines carry the maps as the file's do. Waits until /health answers; returns the
// port, 0 when it did not come up (then `proc` is what ran, for its exit code).
int start_served_jack(std::unique_ptr<child>& proc, const jack_server& srv, const std::string& dir) {
  for (int attempt = 0; attempt < 5; ++attempt) {
    const int port = net_test::free_port();
    proc = std::make_unique<child>(earshot_jack(srv, dir, "--sector-maps --serve " + std::to_string(port)));
    const auto deadline = clock_type::now() + std::chrono::seconds(30);
    while (clock_type::now() < deadline && proc->running()) {
      const net_test::http_reply h = net_test::get(port, "/health");
      if (h.status == 200) {
        // The server answers from its own thread as soon as it listens; the "viewer at" line follows on stderr.
        const auto printed = clock_type::now() + std::chrono::seconds(5);
        while (clock_type::now() < printed && read_text(dir + "/err.txt").find("viewer at") == std::string::npos)
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
        return port;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (proc->running() || read_text(dir + "/err.txt").find("cannot serve") == std::string::npos) return 0;
  }
  return 0;
}

// The streaming client of `path` in a stats line's net_clients (null when it is not listed).
nlohmann::json client_entry(const nlohmann::json& stats, const std::string& path) {
  for (const auto& c : stats.value("net_clients", nlohmann::json::array()))
    if (c.value("path", "") == path) return c;
  return nullptr;
}

// Whether nothing listens on the port any more.
bool port_closed(int port) {
  const int fd = net_test::connect_to(port);
  if (fd < 0) return true;
  ::close(fd);
  return false;
}

}  // namespace

// A live run serves as a file run does: /health, /config, and the /frames stream of a real socket client carries
// every frame line whole and in order, the same objects as the output file, while a scene plays into earshot's
// ports; the viewer's /events stream runs alongside. The stats lines count each client's drops while the run
// goes on; SIGINT ends the streams cleanly (the last chunk), the run exits 0 and the port is closed.
TEST(jack, serve_streams_the_live_frames) {
  const jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-serve");
  std::unique_ptr<child> earshot;
  const int port = start_served_jack(earshot, srv, dir);
  ASSERT_GT(port, 0) << read_text(dir + "/err.txt");
  EXPECT_NE(read_text(dir + "/err.txt").find("viewer at http://127.0.0.1:" + std::to_string(port) + "/"),
            std::string::npos)
      << read_text(dir + "/err.txt");

  const net_test::http_reply health = net_test::get(port, "/health");
  EXPECT_EQ(health.status, 200);
  EXPECT_EQ(nlohmann::json::parse(health.body), nlohmann::json({{"status", "ok"}}));
  const net_test::http_reply config = net_test::get(port, "/config");
  ASSERT_EQ(config.status, 200);
  EXPECT_NE(config.headers.find("application/json"), std::string::npos) << config.headers;
  nlohmann::json cfg;
  ASSERT_NO_THROW(cfg = nlohmann::json::parse(config.body));
  EXPECT_EQ(cfg["type"], "config");
  EXPECT_EQ(cfg["sample_rate_hz"], 48000.0);
  EXPECT_EQ(cfg["num_channels"], 6);
  EXPECT_EQ(cfg["grid"]["points"].size(),
            cfg["grid"]["num_spheres"].get<std::size_t>() * cfg["grid"]["points_per_sphere"].get<std::size_t>());

  stream_client frames(port, "/frames");
  stream_client events(port, "/events");
  ASSERT_TRUE(frames.connected());
  ASSERT_TRUE(events.connected());
  // Both streams are registered once their head has come back; then play the scene.
  const auto head_deadline = clock_type::now() + std::chrono::seconds(30);
  while (clock_type::now() < head_deadline && !(frames.has_head() && events.has_head()))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(frames.has_head() && events.has_head());
  EXPECT_NE(frames.headers().find("Content-Type: application/x-ndjson"), std::string::npos) << frames.headers();
  EXPECT_NE(events.headers().find("Content-Type: text/event-stream"), std::string::npos) << events.headers();
  std::string raw;
  const nlohmann::json p = play(srv, scene_audio(), "", &raw);
  ASSERT_FALSE(p.is_null()) << raw;
  // The 4 s scene is 80 hops: wait until the stream has followed most of it.
  const auto stream_deadline = clock_type::now() + std::chrono::seconds(60);
  while (clock_type::now() < stream_deadline && earshot->running() && frames.chunks().size() < 80)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_GE(frames.chunks().size(), 80u) << read_text(dir + "/err.txt");

  earshot->signal(SIGINT);
  EXPECT_EQ(earshot->wait(30.0), 0) << read_text(dir + "/err.txt");
  expect_whole_output(dir + "/live.jsonl", "interrupted");
  // The server closed both streams with the last chunk before the process ended.
  const auto end_deadline = clock_type::now() + std::chrono::seconds(10);
  while (clock_type::now() < end_deadline && !(frames.ended() && events.ended()))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_TRUE(frames.ended());
  EXPECT_TRUE(events.ended());
  bool complete = false;
  const std::vector<nlohmann::json> got = streamed_lines(frames, &complete);
  EXPECT_TRUE(complete) << "the /frames stream did not end with its last chunk";
  EXPECT_TRUE(port_closed(port)) << "the port is still open after the run";

  // Every streamed line is the output file's line of the same frame (the same object, field for field), and the
  // frame indices increase.
  const auto lines = json_lines(dir + "/live.jsonl");
  std::map<std::int64_t, nlohmann::json> file;
  for (const auto& l : of_type(lines, "frame")) file[l["frame"].get<std::int64_t>()] = l;
  ASSERT_FALSE(got.empty());
  std::int64_t previous = -1;
  std::size_t active = 0;
  for (const auto& g : got) {
    ASSERT_EQ(g["type"], "frame") << g.dump();
    const std::int64_t k = g["frame"].get<std::int64_t>();
    EXPECT_GT(k, previous) << "frame indices must increase";
    previous = k;
    const auto it = file.find(k);
    ASSERT_NE(it, file.end()) << "frame " << k << " is not in the output file";
    EXPECT_EQ(g, it->second) << "frame " << k << " differs from the output file's line";
    EXPECT_TRUE(g.contains("sector_maps")) << "--sector-maps: the stream carries them as the file does";
    if (g.value("active", false)) ++active;
  }
  EXPECT_GT(active, 20u) << "the played scene (80 hops of a loud source) shows in the stream";

  // Counted per client in the stats lines: while the run went on (a periodic line lists the connected /frames
  // client) and at the end (what it was sent, which is what it received, and what it lost, drop-oldest).
  const auto stats = of_type(lines, "stats");
  bool listed_live = false;
  for (const auto& s : stats)
    if (s["final"] == false && !client_entry(s, "/frames").is_null()) listed_live = true;
  EXPECT_TRUE(listed_live) << "no periodic stats line counts the /frames client";
  const auto& last = stats.back();
  ASSERT_TRUE(last.contains("net_dropped_frames")) << last.dump();
  const nlohmann::json fc = client_entry(last, "/frames");
  ASSERT_FALSE(fc.is_null()) << last.dump();
  EXPECT_EQ(fc["frames_sent"].get<std::size_t>(), got.size());
  const auto dropped = fc["dropped_frames"].get<std::size_t>();
  // From the first streamed frame on, the stream holds every frame of the file except those dropped for it.
  std::size_t published = 0;
  for (auto it = file.find(got.front()["frame"].get<std::int64_t>()); it != file.end(); ++it) ++published;
  if (dropped == 0) {
    EXPECT_EQ(got.size(), published) << "every frame, to the last one";
  } else {
    EXPECT_GE(got.size() + dropped, published);
  }
  EXPECT_GE(last["net_dropped_frames"].get<std::size_t>(), dropped);
  std::printf(
      "[ jack     ] /frames client: %zu frames received (%zu active) of %zu published since it connected, "
      "%zu dropped\n",
      got.size(), active, published, dropped);

  // The viewer's compact stream ran alongside: whole events with the quantised energies, in frame order.
  std::size_t n_events = 0;
  previous = -1;
  for (const auto& ch : events.chunks()) {
    if (ch.rfind("data: ", 0) != 0) continue;
    ASSERT_GE(ch.size(), 8u);
    ASSERT_EQ(ch.substr(ch.size() - 2), "\n\n");
    nlohmann::json e;
    ASSERT_NO_THROW(e = nlohmann::json::parse(ch.substr(6, ch.size() - 8)));
    EXPECT_FALSE(e.value("energies_q8", "").empty());
    EXPECT_GT(e["frame"].get<std::int64_t>(), previous);
    previous = e["frame"].get<std::int64_t>();
    ++n_events;
  }
  EXPECT_GE(n_events, 40u);
  EXPECT_FALSE(client_entry(last, "/events").is_null()) << last.dump();
}

// jackd killed under a served run: the run still ends as without --serve (exit 1, output whole, reason
// server_shutdown), the stream of a connected client ends with its last chunk after the final frames, and the
// port is closed.
TEST(jack, serve_stops_when_the_server_is_killed) {
  jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-serve-kill");
  std::unique_ptr<child> earshot;
  const int port = start_served_jack(earshot, srv, dir);
  ASSERT_GT(port, 0) << read_text(dir + "/err.txt");
  stream_client frames(port, "/frames");
  ASSERT_TRUE(frames.connected());
  const auto deadline = clock_type::now() + std::chrono::seconds(30);
  while (clock_type::now() < deadline && earshot->running() && frames.chunks().size() < 10)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_GE(frames.chunks().size(), 10u) << read_text(dir + "/err.txt");
  srv.kill_now();
  EXPECT_EQ(earshot->wait(30.0), 1) << read_text(dir + "/err.txt");
  EXPECT_NE(read_text(dir + "/err.txt").find("went away"), std::string::npos) << read_text(dir + "/err.txt");
  expect_whole_output(dir + "/live.jsonl", "server_shutdown");
  const auto end_deadline = clock_type::now() + std::chrono::seconds(10);
  while (clock_type::now() < end_deadline && !frames.ended())
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  bool complete = false;
  const auto got = streamed_lines(frames, &complete);
  EXPECT_TRUE(complete) << "the /frames stream did not end with its last chunk";
  ASSERT_FALSE(got.empty());
  const auto file_frames = of_type(json_lines(dir + "/live.jsonl"), "frame");
  ASSERT_FALSE(file_frames.empty());
  const auto fc = client_entry(of_type(json_lines(dir + "/live.jsonl"), "stats").back(), "/frames");
  ASSERT_FALSE(fc.is_null());
  if (fc["dropped_frames"] == 0) {
    EXPECT_EQ(got.back(), file_frames.back()) << "the stream ends with the last frame";
  }
  EXPECT_TRUE(port_closed(port)) << "the port is still open after the run";
}

// `earshot ports` lists the capture ports (outputs, physical and software), not the playback ports; --connect
// accepts a list or a pattern and rejects names that do not exist.
TEST(jack, ports_and_connect) {
  const jack_server srv;
  ASSERT_TRUE(srv.ready()) << srv.log();
  const std::string dir = test::temp_dir("jack-ports");
  std::string out;
  ASSERT_EQ(test::run_command("timeout 30 " + test::earshot_cmd() + " ports --jack-server " + srv.name(), &out), 0);
  for (int k = 1; k <= 6; ++k)
    EXPECT_NE(out.find("system:capture_" + std::to_string(k) + "\n"), std::string::npos) << out;
  EXPECT_EQ(out.find("playback"), std::string::npos) << out;
  {
    child earshot(earshot_jack(srv, dir, "--connect 'system:capture_2,system:capture_1'"));
    ASSERT_FALSE(wait_for_output(dir + "/live.jsonl", 0, 30.0, earshot).is_null()) << read_text(dir + "/err.txt");
    ASSERT_EQ(test::run_command("timeout 30 " + test::earshot_cmd() + " ports --jack-server " + srv.name(), &out), 0);
    EXPECT_NE(out.find("earshot:out_1\n"), std::string::npos) << "software capture ports are listed too";
    ASSERT_EQ(test::run_command("timeout 30 jack_lsp -c -s " + srv.name(), &out), 0);
    EXPECT_NE(out.find("earshot:in_1\n   system:capture_2"), std::string::npos) << out;
    EXPECT_NE(out.find("earshot:in_2\n   system:capture_1"), std::string::npos) << out;
    earshot.signal(SIGINT);
    EXPECT_EQ(earshot.wait(20.0), 0);
  }
  {
    child earshot(earshot_jack(srv, dir, "--connect 'system:capture_.*'"));
    ASSERT_FALSE(wait_for_output(dir + "/live.jsonl", 0, 30.0, earshot).is_null()) << read_text(dir + "/err.txt");
    ASSERT_EQ(test::run_command("timeout 30 jack_lsp -c -s " + srv.name(), &out), 0);
    for (int k = 1; k <= 6; ++k)
      EXPECT_NE(out.find("earshot:in_" + std::to_string(k) + "\n   system:capture_" + std::to_string(k)),
                std::string::npos)
          << out;
    earshot.signal(SIGINT);
    EXPECT_EQ(earshot.wait(20.0), 0);
    EXPECT_NE(read_text(dir + "/err.txt").find("connected system:capture_6 -> earshot:in_6"), std::string::npos);
  }
  {
    child earshot(earshot_jack(srv, dir, "--connect 'system:capture_1,system:nope'"));
    EXPECT_EQ(earshot.wait(30.0), 2);
    EXPECT_NE(read_text(dir + "/err.txt").find("system:nope"), std::string::npos) << read_text(dir + "/err.txt");
  }
}

// No server by that name: exit 1 with a message that says so (and no auto-started jackd).
TEST(jack, no_server_is_a_clear_failure) {
  const std::string dir = test::temp_dir("jack-none");
  std::string out;
  EXPECT_EQ(test::run_command("JACK_NO_START_SERVER=1 timeout 30 " + test::earshot_cmd() +
                                  " ports --jack-server earshot_no_such_server 2>&1",
                              &out),
            1);
  EXPECT_NE(out.find("no such server"), std::string::npos) << out;
  EXPECT_EQ(test::run_command("JACK_NO_START_SERVER=1 timeout 30 " + test::earshot_cmd() + " run --config " + roman +
                                  " --jack --jack-server earshot_no_such_server --output " + dir + "/o.jsonl 2>&1",
                              &out),
            1);
  EXPECT_NE(out.find("earshot_no_such_server"), std::string::npos) << out;
}

#else

TEST(jack, skipped_without_jack) { GTEST_SKIP() << "built without JACK (no EARSHOT_HAVE_JACK)"; }

#endif
