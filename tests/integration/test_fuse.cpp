// SPDX-License-Identifier: MIT
// `earshot fuse` end to end (docs/fuse.md): a real mosquitto broker on a free loopback port, two `earshot run
// --mqtt` processes (one per array file of a two-array scene from `earshot simulate`) and `earshot fuse`; the
// fused lines are scored against the world truth with `earshot eval`, and are the same on the broker's
// earshot/fused/frame. Then one array's broker connection is cut for 5 s (through a TCP relay the test owns):
// fusion goes on from the other array with the same ids and takes the array back when it reconnects.
// Artefacts go to <build>/test-artifacts/fuse/.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <map>
#include <mutex>
#include <set>

#include "mqtt_support.hpp"

namespace {

using namespace mqtt_test;

const std::string fuse_artifacts = fs::path(EARSHOT_BINARY).parent_path().string() + "/test-artifacts/fuse";

// Two arrays 3.5 m apart, a static white-noise source and a pink one walking (free field: quick to render).
std::string render_scene() {
  fs::create_directories(fuse_artifacts);
  const std::string dir = fuse_artifacts + "/scene";
  if (fs::exists(dir + "/truth.json")) return dir;
  const std::string tmp = dir + "." + std::to_string(::getpid());
  fs::create_directories(tmp);
  std::ofstream(tmp + "/two.scene")
      << "scene{ duration: 16 seed: 3 snr_db: 25\n"
         "  array_1{ name: left posx: 1.75 posy: 1.2 posz: 1.2 yaw: 60 }\n"
         "  array_2{ name: right posx: 5.25 posy: 1.2 posz: 1.2 yaw: 120 }\n"
         "  source_1{ signal: white level_db: -16 motion: fixed position_1{ x: 5.5 y: 3.4 z: 1.5 } }\n"
         "  source_2{ signal: pink level_db: -8 motion: path position_1{ t: 0 x: 2.0 y: 3.6 z: 1.6 }\n"
         "            position_2{ t: 16 x: 3.5 y: 4.4 z: 1.6 } }\n}\n";
  const std::string cmd = std::string(EARSHOT_BINARY) + " simulate --config " + EARSHOT_SOURCE_DIR +
                          "/configs/roman.conf --scene " + tmp + "/two.scene --output " + tmp + "/two.wav --truth " +
                          tmp + "/truth.json 2> " + tmp + "/simulate.err";
  if (run_command(cmd) != 0) return "";
  // The tests of this file run in parallel processes (ctest -j): the first rendering to land is kept, the
  // others (the same seeded scene) are dropped.
  std::error_code ec;
  fs::rename(tmp, dir, ec);
  if (ec) {
    fs::remove_all(tmp, ec);
    if (!fs::exists(dir + "/truth.json")) return "";
  }
  return dir;
}

// A TCP relay on 127.0.0.1 to the broker; cut() closes its connections, and until restore() every new connection
// is closed as soon as it is accepted (the port stays bound, so that restore() cannot lose it).
class relay {
 public:
  explicit relay(int target) : target_(target), port_(free_port()) {
    listen_now();
    thread_ = std::thread([this] { loop(); });
  }
  ~relay() {
    stop_ = true;
    thread_.join();
    close_all();
    if (listen_fd_ >= 0) ::close(listen_fd_);
  }
  std::string url() const { return "mqtt://127.0.0.1:" + std::to_string(port_); }
  void cut() {
    std::lock_guard lock(mutex_);
    close_all();
    cut_ = true;
  }
  void restore() {
    std::lock_guard lock(mutex_);
    cut_ = false;
  }

 private:
  void listen_now() {
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    const int one = 1;
    ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port_));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_fd_, 8) != 0)
      ADD_FAILURE() << "relay: cannot listen on " << port_ << ": " << std::strerror(errno);
  }
  void close_all() {
    for (auto [a, b] : pairs_) {
      ::close(a);
      ::close(b);
    }
    pairs_.clear();
  }
  void loop() {
    while (!stop_) {
      std::vector<pollfd> fds;
      {
        std::lock_guard lock(mutex_);
        if (listen_fd_ >= 0) fds.push_back({listen_fd_, POLLIN, 0});
        for (auto [a, b] : pairs_) {
          fds.push_back({a, POLLIN, 0});
          fds.push_back({b, POLLIN, 0});
        }
      }
      if (::poll(fds.data(), fds.size(), 20) <= 0) continue;
      std::lock_guard lock(mutex_);
      for (const auto& p : fds) {
        if (!(p.revents & (POLLIN | POLLHUP | POLLERR))) continue;
        if (p.fd == listen_fd_) {
          const int c = ::accept(listen_fd_, nullptr, nullptr);
          if (cut_) {
            if (c >= 0) ::close(c);
            continue;
          }
          const int s = connect_to(target_);
          if (c >= 0 && s >= 0)
            pairs_.push_back({c, s});
          else {
            if (c >= 0) ::close(c);
            if (s >= 0) ::close(s);
          }
          continue;
        }
        for (std::size_t i = 0; i < pairs_.size(); ++i) {
          auto [a, b] = pairs_[i];
          if (p.fd != a && p.fd != b) continue;
          char buf[65536];
          const ssize_t n = ::read(p.fd, buf, sizeof buf);
          const int other = p.fd == a ? b : a;
          if (n <= 0 || ::write(other, buf, static_cast<std::size_t>(n)) != n) {
            ::close(a);
            ::close(b);
            pairs_.erase(pairs_.begin() + static_cast<std::ptrdiff_t>(i));
          }
          break;
        }
      }
    }
  }
  int target_, port_, listen_fd_ = -1;
  std::atomic<bool> stop_{false};
  bool cut_ = false;
  std::mutex mutex_;
  std::vector<std::pair<int, int>> pairs_;
  std::thread thread_;
};

std::vector<nlohmann::json> json_lines(const std::string& path) {
  std::vector<nlohmann::json> out;
  std::ifstream f(path);
  std::string l;
  while (std::getline(f, l))
    if (!l.empty()) out.push_back(nlohmann::json::parse(l));
  return out;
}

pid_t start_fuse(const broker& b, const std::string& out, const std::string& err) {
  const pid_t pid =
      spawn({EARSHOT_BINARY, "fuse", "--mqtt", b.url(), "--arrays", "left,right", "--output", out, "--until-end"},
            "/dev/null", err);
  // Subscribed once its first stats line (after 1 s) is written.
  for (int i = 0; i < 100 && read_text(out).find("\"stats\"") == std::string::npos; ++i)
    std::this_thread::sleep_for(50ms);
  return pid;
}

// The run's output and log are DIR/TAGNAME.run.jsonl and .run.err: each test its own TAG, as the tests of this
// file run in parallel processes on the one rendered scene.
pid_t start_run(const std::string& dir, const std::string& name, const std::string& url, bool realtime,
                const std::string& tag) {
  std::vector<std::string> args = {EARSHOT_BINARY,
                                   "run",
                                   "--config",
                                   dir + "/two_" + name + ".conf",
                                   "--input",
                                   dir + "/two_" + name + ".wav",
                                   "--output",
                                   dir + "/" + tag + name + ".run.jsonl",
                                   "--no-progress",
                                   "--mqtt",
                                   url};
  if (realtime) args.push_back("--realtime");
  return spawn(args, "/dev/null", dir + "/" + tag + name + ".run.err");
}

TEST(fuse, two_runs_through_a_broker_are_fused_in_world_coordinates) {
  REQUIRE_MQTT();
  const std::string dir = render_scene();
  ASSERT_FALSE(dir.empty()) << read_text(fuse_artifacts + "/scene/simulate.err");
  broker b("fuse");
  subscriber sub(b, "fuse", {"earshot/fused/frame", "earshot/fused/end"});
  ASSERT_TRUE(sub.ready());
  const std::string out = dir + "/fused.jsonl", err = dir + "/fused.err";
  fs::remove(out);
  const pid_t fuse = start_fuse(b, out, err);
  ASSERT_NE(read_text(out).find("\"stats\""), std::string::npos) << read_text(err);
  const pid_t left = start_run(dir, "left", b.url(), false, ""), right = start_run(dir, "right", b.url(), false, "");
  EXPECT_EQ(reap(left), 0) << read_text(dir + "/left.run.err");
  EXPECT_EQ(reap(right), 0) << read_text(dir + "/right.run.err");
  EXPECT_EQ(reap(fuse), 0) << read_text(err);  // --until-end: both end lines came
  ASSERT_TRUE(sub.wait_for("earshot/fused/end", 10s));
  sub.stop();

  const auto lines = json_lines(out);
  std::vector<std::string> fused_text;
  {
    std::ifstream f(out);
    std::string l;
    while (std::getline(f, l))
      if (l.find("\"type\":\"fused\"") != std::string::npos) fused_text.push_back(l);
  }
  const auto run_frames = json_lines(dir + "/left.run.jsonl").size() - 2;  // frame lines (stats and end aside)
  ASSERT_GT(fused_text.size(), run_frames * 9 / 10) << read_text(err);
  EXPECT_EQ(sub.payloads("earshot/fused/frame"), fused_text);
  std::size_t both = 0;  // lines with a source fused from both arrays
  for (const auto& j : lines)
    if (j["type"] == "fused") {
      bool two = false;
      for (const auto& s : j["sources"]) {
        for (const char* k : {"id", "x", "y", "z", "sigma_m", "arrays", "speech"}) ASSERT_TRUE(s.contains(k)) << k;
        two = two || s["arrays"].size() == 2;
      }
      both += two ? 1 : 0;
    }
  EXPECT_GT(both, fused_text.size() * 8 / 10);
  EXPECT_EQ(lines.back()["type"], "end");

  // Scored against the world truth.
  ASSERT_EQ(run_command(std::string(EARSHOT_BINARY) + " eval --truth " + dir + "/truth.json --estimates " + out +
                        " --json > " + dir + "/fused.eval.json"),
            0);
  const auto ev = nlohmann::json::parse(read_text(dir + "/fused.eval.json"));
  std::printf("fused: %zu lines; median %.3f m, p90 %.3f m, detection %.3f, id switches %d\n", fused_text.size(),
              ev["median_m"].get<double>(), ev["p90_m"].get<double>(), ev["detection_share"].get<double>(),
              ev["id_switches"].get<int>());
  EXPECT_LT(ev["median_m"].get<double>(), 0.3);
  EXPECT_LT(ev["p90_m"].get<double>(), 0.6);
  EXPECT_GT(ev["detection_share"].get<double>(), 0.8);
  EXPECT_EQ(ev["id_switches"], 0);
}

TEST(fuse, an_array_cut_from_the_broker_for_5_s_is_bridged_and_taken_back) {
  REQUIRE_MQTT();
  const std::string dir = render_scene();
  ASSERT_FALSE(dir.empty());
  broker b("fuse_cut");
  relay r(b.port());
  const std::string out = dir + "/cut.jsonl", err = dir + "/cut.err";
  fs::remove(out);
  const pid_t fuse = start_fuse(b, out, err);
  const pid_t left = start_run(dir, "left", b.url(), true, "cut_"),
              right = start_run(dir, "right", r.url(), true, "cut_");
  std::this_thread::sleep_for(4s);
  r.cut();
  const auto cut_at = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(5s);
  r.restore();
  std::printf("right's connection cut for %.1f s\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - cut_at).count());
  EXPECT_EQ(reap(left), 0);
  EXPECT_EQ(reap(right), 0) << read_text(dir + "/cut_right.run.err");
  EXPECT_EQ(reap(fuse), 0) << read_text(err);
  EXPECT_NE(read_text(dir + "/cut_right.run.err").find("connected to " + r.url() + " again"), std::string::npos);

  // The fused lines: both arrays, then left alone (for about the cut and the reconnection back-off), then both.
  const auto lines = json_lines(out);
  std::vector<int> phase;  // per fused line: 2 when a source has both arrays, 1 with left only
  std::set<long long> ids_before, ids_alone, ids_after;
  double alone_from = -1, alone_to = -1;
  for (const auto& j : lines) {
    if (j["type"] != "fused" || j["sources"].empty()) continue;
    std::size_t most = 0;
    for (const auto& s : j["sources"]) most = std::max(most, s["arrays"].size());
    const int p = static_cast<int>(most);
    const double t = j["t"].get<double>();
    const bool seen_alone = alone_from >= 0;
    auto& ids = p == 1 ? ids_alone : (seen_alone ? ids_after : ids_before);
    for (const auto& s : j["sources"]) ids.insert(s["id"].get<long long>());
    if (p == 1) {
      if (alone_from < 0) alone_from = t;
      alone_to = t;
    }
    phase.push_back(p);
  }
  std::printf("left alone from t %.2f to %.2f; ids before %zu, alone %zu, after %zu\n", alone_from, alone_to,
              ids_before.size(), ids_alone.size(), ids_after.size());
  ASSERT_GE(alone_from, 0) << "no fused line from the left array alone";
  EXPECT_GE(alone_to - alone_from, 4.0);  // the cut lasted 5 s
  EXPECT_LE(alone_to - alone_from, 9.0);  // and the array came back (back-off 1, 2, 4 s)
  ASSERT_FALSE(ids_after.empty()) << "no fused line with both arrays after the cut";
  // The sources fused before the cut go on, under the same ids, while left sees them alone, and after.
  for (long long id : ids_alone) EXPECT_TRUE(ids_before.count(id)) << "new id " << id << " while right was away";
  for (long long id : ids_after) EXPECT_TRUE(ids_before.count(id)) << "new id " << id << " after right came back";
  // fuse saw right missing, and said so in its stats.
  nlohmann::json final_stats;
  for (const auto& j : lines)
    if (j["type"] == "stats") final_stats = j;
  EXPECT_GT(final_stats["arrays"]["right"]["missing_steps"].get<int>(), 60);
  EXPECT_EQ(final_stats["arrays"]["left"]["missing_steps"].get<int>(), 0);
}

// The scene (scenes/fusion/two_arrays.scene: a 7 x 6 x 3 m room, RT60 0.5 s, two ROMAN heads 3.5 m
// apart, one talker walking and one standing, both speech), both arrays run from their files and fused by
// `earshot fuse --replay` (no broker: the frames arrive in stamp order, so the result is the same in every run),
// scored against the world truth. The targets are median <= 0.25 m, p90 <= 0.5 m, no fused id switch.
// Measured 0.173 m, 0.417 m, 0 with the arrays' outputs of 2026-12-18 before the noise reducer's change of that
// day (issue 14 item 1), 0.246 m, 0.592 m, 2 id switches, detection 0.855 after it, and 0.282 m, 0.770 m, 0 id
// switches, detection 0.967 since the noise reducer no longer takes an incoherent frame for the learnt (incoherent)
// noise (2026-12-21): each array's own tracker now holds both talkers better (left walker tracked 91 -> 99 %, 2 -> 0
// id switches; right walker 78 -> 89 %), the standing talker is fused in 95 % of its frames instead of 85 %, and
// those frames carry the left array's 4-13 deg direction error at 4.6 m into the fix (its fused median 0.38 ->
// 0.42 m). Since a coasting array track's direction uncertainty grows with the time since its last active frame
// (docs/fuse.md "Coasting tracks"): 0.253 m, 0.703 m, 0 id switches, detection 0.924 (the standing talker's
// stretch seen by the right array alone sits 1.08 m instead of 0.87 m from it, past the 1 m gate). So the id-switch
// bound is the target (0), detection 0.9, and median and p90 are bounded at the measured level with a 10 % margin
// (tightened from 0.31 / 0.85); the median and p90 targets are not met (docs/ACCURACY.md). The replay is
// deterministic.
TEST(fuse, replay_of_two_talkers_in_a_room_is_fused_in_metres) {
  const std::string dir = fuse_artifacts + "/replay";
  fs::create_directories(dir);
  const std::string bin = EARSHOT_BINARY;
  ASSERT_EQ(run_command(bin + " simulate --config " + EARSHOT_SOURCE_DIR + "/configs/roman.conf --scene " +
                        EARSHOT_SOURCE_DIR + "/scenes/fusion/two_arrays.scene --output " + dir + "/two.wav --truth " +
                        dir + "/truth.json 2> " + dir + "/simulate.err"),
            0)
      << read_text(dir + "/simulate.err");
  for (const std::string side : {"left", "right"})
    ASSERT_EQ(run_command(bin + " run --config " + dir + "/two_" + side + ".conf --input " + dir + "/two_" + side +
                          ".wav --output " + dir + "/" + side + ".jsonl 2> " + dir + "/" + side + ".err"),
              0)
        << read_text(dir + "/" + side + ".err");
  const std::string replay = " --replay " + dir + "/two_left.conf " + dir + "/left.jsonl --replay " + dir +
                             "/two_right.conf " + dir + "/right.jsonl";
  ASSERT_EQ(run_command(bin + " fuse" + replay + " --output " + dir + "/fused.jsonl 2> " + dir + "/fuse.err"), 0)
      << read_text(dir + "/fuse.err");
  // Every frame of both arrays was used, none late, and the last lines are the final stats and the end.
  std::vector<nlohmann::json> lines;
  {
    std::istringstream in(read_text(dir + "/fused.jsonl"));
    for (std::string l; std::getline(in, l);) lines.push_back(nlohmann::json::parse(l));
  }
  ASSERT_GE(lines.size(), 2u);
  EXPECT_EQ(lines.back()["type"], "end");
  // Both sources are talkers: every fused source carries the arrays' speech probability, and it says speech
  // (measured: mean 0.98, 10th percentile 0.92).
  std::vector<double> speech;
  std::size_t sources = 0;
  for (const auto& j : lines)
    if (j["type"] == "fused")
      for (const auto& src : j["sources"]) {
        ++sources;
        if (src["speech"].is_number()) speech.push_back(src["speech"].get<double>());
      }
  ASSERT_GT(sources, 400u);
  EXPECT_EQ(speech.size(), sources) << "fused sources without a speech probability";
  std::sort(speech.begin(), speech.end());
  EXPECT_GE(speech[speech.size() / 10], 0.8);
  const auto& st = lines[lines.size() - 2];
  ASSERT_EQ(st["type"], "stats");
  EXPECT_EQ(st["fused_frames"], 400);
  for (const std::string side : {"left", "right"}) {
    EXPECT_EQ(st["arrays"][side]["frames"], 400) << side;
    EXPECT_EQ(st["arrays"][side]["used_frames"], 400) << side;
    EXPECT_EQ(st["arrays"][side]["late_frames"], 0) << side;
  }
  ASSERT_EQ(run_command(bin + " eval --truth " + dir + "/truth.json --estimates " + dir + "/fused.jsonl --json > " +
                        dir + "/fused.eval.json"),
            0);
  const auto ev = nlohmann::json::parse(read_text(dir + "/fused.eval.json"));
  std::printf("replayed fusion: median %.3f m, p90 %.3f m, detection %.3f, id switches %d\n",
              ev["median_m"].get<double>(), ev["p90_m"].get<double>(), ev["detection_share"].get<double>(),
              ev["id_switches"].get<int>());
  // Measured 0.195 m, 0.460 m, 0.976 (docs/ACCURACY.md "Several arrays fused"); bounds about 10 % above.
  EXPECT_LE(ev["median_m"].get<double>(), 0.215);
  EXPECT_LE(ev["p90_m"].get<double>(), 0.51);
  EXPECT_GE(ev["detection_share"].get<double>(), 0.95);
  EXPECT_EQ(ev["id_switches"].get<int>(), 0);

  // Bad use: --replay and --mqtt together, a config or frames file that is not there: exit 2, naming it.
  EXPECT_EQ(WEXITSTATUS(run_command(bin + " fuse --mqtt mqtt://127.0.0.1:1" + replay + " --output /dev/null 2> " + dir +
                                    "/both.err")),
            2);
  EXPECT_NE(read_text(dir + "/both.err").find("--replay"), std::string::npos) << read_text(dir + "/both.err");
  EXPECT_EQ(WEXITSTATUS(run_command(bin + " fuse --replay " + dir + "/two_left.conf " + dir +
                                    "/absent.jsonl --output /dev/null 2> " + dir + "/absent.err")),
            2);
  EXPECT_NE(read_text(dir + "/absent.err").find("absent.jsonl"), std::string::npos) << read_text(dir + "/absent.err");
}

}  // namespace
