// SPDX-License-Identifier: MIT
// The network server and viewer with real parts (issue 5): `earshot run --serve` streaming a simulated scene,
// a real headless Chromium (Debian's chromium, driven by tests/viewer/viewer_probe.mjs through playwright-core)
// reading the page's own state, a program client on /frames, and stalled and many clients against throughput.
// Artefacts (screenshot, scenes, outputs) go to <build>/test-artifacts/viewer/.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "net_support.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

const std::string artifacts = fs::path(EARSHOT_BINARY).parent_path().string() + "/test-artifacts/viewer";
const std::string source_dir = EARSHOT_SOURCE_DIR;
using namespace net_test;

// A simulated scene: one white-noise source at azimuth 60 (the centre of sector 6 of 36), elevation 0, 1.5 m.
constexpr double source_azimuth_deg = 60.0;
constexpr int source_sector = 6;

std::string scene_audio(double duration_s) {
  const std::string wav = net_test::scene_audio(artifacts, duration_s);
  EXPECT_FALSE(wav.empty()) << "earshot simulate failed";
  return wav;
}

double angle_diff_deg(double a, double b) {
  double d = std::fmod(a - b + 540.0, 360.0) - 180.0;
  return std::abs(d);
}

TEST(viewer_server, endpoints_and_bad_requests) {
  served_run run(scene_audio(6), artifacts + "/endpoints", true);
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
  EXPECT_EQ(http(port, std::string(20000, 'x')).status, 400) << "not a request line (tests/integration/test_http.cpp)";
  EXPECT_EQ(http(port, "GET / HTTP/1.1\r\nX-Big: " + std::string(20000, 'x')).status, 431);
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
  served_run run(scene_audio(6), artifacts + "/frames_stream", true);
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
  // The file and the stream get the same line, built once per frame (the run layer's frame_record).
  EXPECT_EQ(run.stats()["frame_json_built"], run.stats()["frames"]) << "each frame's line built once";
}

TEST(viewer_browser, chromium_sees_the_source) {
  ASSERT_TRUE(fs::exists("/usr/bin/chromium")) << "chromium is missing: run scripts/setup.sh full";
  ASSERT_TRUE(fs::exists(source_dir + "/viewer/node_modules/playwright-core"))
      << "viewer/node_modules is missing: run scripts/setup.sh (npm ci in viewer/)";
  served_run run(scene_audio(30), artifacts + "/browser", true);
  ASSERT_TRUE(run.started()) << run.err_text();
  const std::string shot = artifacts + "/viewer.png", out = artifacts + "/browser_probe.json";
  const std::string cmd = "node " + source_dir +
                          "/tests/viewer/viewer_probe.mjs http://127.0.0.1:" + std::to_string(run.port()) + "/ " +
                          shot + " 3 > " + out + " 2>" + artifacts + "/browser_probe.stderr";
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
  // Every frame the server sent while we watched reached the page, none skipped or dropped: what "the viewer
  // keeps up with the hop rate" means, counted rather than timed.
  EXPECT_EQ(r["window_frames_received"].get<int>(), r["window_frames_sent"].get<int>()) << text.substr(0, 400);
  EXPECT_EQ(st["dropped_frames"].get<int>(), 0) << "frames skipped by the page";
  EXPECT_GE(r["window_frames_received"].get<int>(), 20) << "a live stream while we watched";
  // The wall-clock rate in the page (performance.now) is 20.0 +- 0.4 frames/s on an idle machine, but under
  // `ctest -j2` the browser's main thread is descheduled and catches up in bursts (once measured outside
  // 20 +- 2). This bound only says the stream is paced live (not a replay at full speed, not stalled).
  EXPECT_GT(rate, 10.0) << "frames arrive at about the hop rate (50 ms)";
  EXPECT_LT(rate, 40.0) << "frames arrive at about the hop rate (50 ms)";
  EXPECT_LT(angle_diff_deg(st["reddest_point_azimuth"].get<double>(), source_azimuth_deg), 10.0)
      << text.substr(0, 2000);
  EXPECT_EQ(st["sector_max"]["sector"].get<int>(), source_sector) << st["sector_max"].dump();
  EXPECT_TRUE(st["errors"].empty()) << st["errors"].dump();
  for (const auto& e : r["console_errors"])  // the EventSource's reconnect after the run ended is expected
    EXPECT_NE(e.get<std::string>().find("ERR_CONNECTION_REFUSED"), std::string::npos) << e;
  EXPECT_FALSE(st["webgl"].is_null()) << "WebGL context";
  // Talking tracks (speech >= 0.5) are the ones the page draws green.
  ASSERT_TRUE(st["tracks"].is_array()) << st.dump().substr(0, 400);
  std::vector<std::int64_t> talking;
  for (const auto& t : st["tracks"]) {
    ASSERT_TRUE(t.contains("speech")) << t.dump();
    if (t["speech"].get<double>() >= 0.5) talking.push_back(t["id"].get<std::int64_t>());
  }
  EXPECT_EQ(st["talking_tracks"].get<std::vector<std::int64_t>>(), talking) << st["tracks"].dump();
  EXPECT_GT(fs::file_size(shot), 10000u) << "screenshot " << shot;
  EXPECT_EQ(run.wait_exit(), 0) << run.err_text();
}

TEST(viewer_server, stalled_and_many_clients_do_not_slow_the_pipeline) {
  // What a client could do to the pipeline thread: make it work more (building and queueing frames for it) or
  // make it wait (a blocking write, a lock held while writing). Both are measured on that thread by the run
  // itself (stats, docs/output.md): its CPU time per frame (CLOCK_THREAD_CPUTIME_ID, which other threads and
  // processes do not touch) and the voluntary context switches inside the publishing hook (each one a wait).
  // Wall-clock throughput is printed too, but on two cores shared with other jobs (and with the server thread
  // itself) it measured -11% to +35% between identical runs, so it only guards against a pipeline slowed to half.
  // Runs alternate (no client, clients) so that a change of machine load hits both; best of each.
  const std::string input = scene_audio(40);
  constexpr int pairs = 4;
  struct sample {
    double cpu_ms = 0, rtf = 0, publish_ms = 0, publish_cpu_ms = 0, publish_max_ms = 0;
    std::int64_t waits = 0, frames = 0;
  };
  auto sample_of = [](served_run& r) {
    EXPECT_EQ(r.wait_exit(), 0) << r.err_text();
    const auto st = r.stats();
    sample s;
    s.cpu_ms = st["pipeline_thread_cpu_ms_per_frame"].get<double>();
    s.rtf = st["realtime_factor"].get<double>();
    s.publish_ms = st["net_publish_ms_per_frame"].get<double>();
    s.publish_cpu_ms = st["net_publish_cpu_ms_per_frame"].get<double>();
    s.publish_max_ms = st["net_publish_max_ms"].get<double>();
    s.waits = st["net_publish_waits"].get<std::int64_t>();
    s.frames = st["frames"].get<std::int64_t>();
    return s;
  };
  std::vector<sample> base, loaded;
  nlohmann::json loaded_stats;
  std::size_t bytes_min = SIZE_MAX;
  for (int i = 0; i < pairs; ++i) {
    {
      served_run r(input, artifacts + "/throughput_base", false);
      ASSERT_TRUE(r.started()) << r.err_text();
      base.push_back(sample_of(r));
    }
    served_run r(input, artifacts + "/throughput_loaded", false);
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
    loaded.push_back(sample_of(r));
    for (auto& t : readers) t.join();
    ::close(stalled_events);
    ::close(stalled_frames);
    bytes_min = std::min(bytes_min, bytes.load());
    loaded_stats = r.stats();
  }
  auto best = [](const std::vector<sample>& v, double sample::*m, bool low) {
    double b = v[0].*m;
    for (const auto& s : v) b = low ? std::min(b, s.*m) : std::max(b, s.*m);
    return b;
  };
  const double cpu_base = best(base, &sample::cpu_ms, true), cpu_loaded = best(loaded, &sample::cpu_ms, true);
  const double rtf_base = best(base, &sample::rtf, false), rtf_loaded = best(loaded, &sample::rtf, false);
  // The work clients add is done in the publishing hook; its CPU time is measured on its own, free of the
  // noise of the stages (which do the same work either way). Median over the loaded runs.
  auto median = [](std::vector<double> v) {  // of the pairs' values (pairs is even)
    std::sort(v.begin(), v.end());
    return 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  };
  std::vector<double> extra;
  for (int i = 0; i < pairs; ++i) extra.push_back(loaded[i].publish_cpu_ms - base[i].publish_cpu_ms);
  const double extra_ms = median(extra);
  std::int64_t waits = 0, frames = 0;
  double publish_max = 0;
  for (const auto& s : loaded) {
    waits += s.waits;
    frames += s.frames;
    publish_max = std::max(publish_max, s.publish_max_ms);
  }
  for (int i = 0; i < pairs; ++i)
    std::printf(
        "pair %d: thread cpu ms/frame %.4f vs %.4f, publish cpu ms/frame %.4f vs %.4f, publish wall "
        "ms/frame %.4f vs %.4f, realtime factor %.1f vs %.1f, waits %lld vs %lld\n",
        i, base[i].cpu_ms, loaded[i].cpu_ms, base[i].publish_cpu_ms, loaded[i].publish_cpu_ms, base[i].publish_ms,
        loaded[i].publish_ms, base[i].rtf, loaded[i].rtf, static_cast<long long>(base[i].waits),
        static_cast<long long>(loaded[i].waits));
  std::printf(
      "pipeline thread CPU per frame: no client %.4f ms, stalled + 20 clients %.4f ms (ratio %.3f); "
      "added by clients in the hook %.4f ms (%.1f%%); "
      "realtime factor %.1f vs %.1f (ratio %.3f); waits while publishing %lld in %lld frames; "
      "longest publish %.3f ms; net_dropped_frames %s\n",
      cpu_base, cpu_loaded, cpu_loaded / cpu_base, extra_ms, 100.0 * extra_ms / cpu_base, rtf_base, rtf_loaded,
      rtf_loaded / rtf_base, static_cast<long long>(waits), static_cast<long long>(frames), publish_max,
      loaded_stats["net_dropped_frames"].dump().c_str());
  // The bound: within 10% of the run with no client, in the pipeline thread's own time per frame: the
  // work the clients add (measured in the hook, where it is done) ...
  EXPECT_LT(extra_ms, 0.10 * cpu_base) << "clients make the pipeline thread work more than 10% harder";
  // ... and the whole thread, which also sees any other effect (cache, the server thread's work landing on this
  // thread). Identical runs here differed by up to 20% in thread CPU time under the other jobs' load (the stages'
  // memory traffic competes), so the whole-thread bound is 25%, on the median of the pairs' ratios: each pair runs
  // its two back to back, under the same load (the best of each over all runs once compared a no-client run of
  // 0.86 ms with loaded ones, when the other no-client runs took 0.93-1.15 ms).
  std::vector<double> ratios;
  for (int i = 0; i < pairs; ++i) ratios.push_back(loaded[i].cpu_ms / base[i].cpu_ms);
  const double ratio = median(ratios);
  std::printf("pipeline thread CPU, loaded / no client, median over the pairs: %.3f\n", ratio);
  EXPECT_LT(ratio, 1.25) << "clients make the pipeline thread work harder";
  // Never waiting for a client: a blocking write, or a lock held across one, waits on nearly every frame once
  // the stalled client's socket is full; a short contended lock with the server thread may wait now and then.
  EXPECT_LT(static_cast<double>(waits), 0.02 * static_cast<double>(frames)) << "the pipeline waited while publishing";
  EXPECT_GT(rtf_loaded, 0.5 * rtf_base) << "clients must not stall the pipeline";
  EXPECT_GT(bytes_min, 1000000u) << "the 20 readers were served";
  EXPECT_GT(loaded_stats["net_dropped_frames"].get<std::uint64_t>(), 0u) << loaded_stats.dump();
  EXPECT_EQ(loaded_stats["net_clients"].size(), 22u) << loaded_stats.dump();
  int stalled_counted = 0;
  for (const auto& c : loaded_stats["net_clients"])
    if (c["dropped_frames"].get<std::uint64_t>() > 0) ++stalled_counted;
  EXPECT_GE(stalled_counted, 2) << "both stalled clients' drops are counted: " << loaded_stats["net_clients"].dump();
}

}  // namespace
