// SPDX-License-Identifier: MIT
// MQTT output (docs/mqtt.md) against a real broker: each test starts Debian's mosquitto on a free loopback port
// and subscribes with mosquitto_sub. Every frame arrives in order and byte-equal to the JSON Lines file; the
// config is retained; a broker killed and restarted mid-run is reconnected to and the drops add up; a refused
// connection is exit 1 and a malformed URL exit 2; a stalled broker (SIGSTOP) neither holds the run nor costs the
// pipeline thread. Artefacts go to <build>/test-artifacts/mqtt/.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "mqtt_support.hpp"
#include "net_support.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using namespace net_test;
using namespace mqtt_test;

std::string scene(double duration_s) {
  const std::string wav = net_test::scene_audio(artifacts, duration_s);
  EXPECT_FALSE(wav.empty()) << "earshot simulate failed";
  return wav;
}

nlohmann::json last_of_type(const served_run& r, const std::string& type) {
  nlohmann::json found;
  for (const auto& j : r.lines())
    if (j["type"] == type) found = j;
  return found;
}

TEST(mqtt, every_frame_arrives_in_order_and_the_config_is_retained) {
  REQUIRE_MQTT();
  const std::string input = scene(6);
  broker b("order");
  const std::string prefix = "earshot/earshot";  // array.name defaults to earshot
  subscriber sub(b, "order", {prefix + "/frame", prefix + "/tracks", prefix + "/stats", prefix + "/end"});
  ASSERT_TRUE(sub.ready());
  served_run run(input, artifacts + "/order", false, false, {"--mqtt", b.url()});
  ASSERT_EQ(run.wait_exit(), 0) << run.err_text();
  ASSERT_TRUE(sub.wait_for(prefix + "/end", 10s));
  sub.stop();

  std::vector<std::string> frames;
  std::vector<nlohmann::json> frame_json;
  for (const auto& l : run.raw_lines()) {
    const auto j = nlohmann::json::parse(l);
    if (j["type"] == "frame") {
      frames.push_back(l);
      frame_json.push_back(j);
    }
  }
  ASSERT_GT(frames.size(), 100u);
  const auto got = sub.payloads(prefix + "/frame");
  ASSERT_EQ(got.size(), frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) ASSERT_EQ(got[i], frames[i]) << "frame " << i;
  // tracks: the frame's tracks with its t and frame number.
  const auto tracks = sub.payloads(prefix + "/tracks");
  ASSERT_EQ(tracks.size(), frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto j = nlohmann::json::parse(tracks[i]);
    EXPECT_EQ(j["type"], "tracks");
    EXPECT_EQ(j["frame"], frame_json[i]["frame"]);
    EXPECT_EQ(j["t"], frame_json[i]["t"]);
    EXPECT_EQ(j["tracks"], frame_json[i]["tracks"]);
  }
  const auto stats = sub.payloads(prefix + "/stats"), ends = sub.payloads(prefix + "/end");
  ASSERT_EQ(stats.size(), 1u);
  ASSERT_EQ(ends.size(), 1u);
  const auto end = nlohmann::json::parse(ends[0]);
  EXPECT_EQ(ends[0], run.raw_lines().back());
  EXPECT_EQ(end["mqtt_delivered_frames"].get<std::int64_t>(), static_cast<std::int64_t>(frames.size()));
  EXPECT_EQ(end["mqtt_dropped_frames"], 0);
  EXPECT_EQ(end["mqtt_lost_frames"], 0);

  // The config is retained: a subscriber connecting after the run gets it, the text of --print-config.
  const std::string cfg = artifacts + "/order.config";
  ASSERT_EQ(run_command(std::string(sub_binary) + " -h 127.0.0.1 -p " + std::to_string(b.port()) + " -t " + prefix +
                        "/config -C 1 -W 5 > " + cfg),
            0);
  const std::string printed = artifacts + "/order.print_config";
  ASSERT_EQ(run_command(std::string(EARSHOT_BINARY) + " run --config " + EARSHOT_SOURCE_DIR +
                        "/configs/roman.conf --print-config > " + printed),
            0);
  EXPECT_EQ(read_text(cfg), read_text(printed) + "\n");  // mosquitto_sub adds a newline
}

TEST(mqtt, array_name_is_a_word_and_names_the_prefix) {
  REQUIRE_MQTT();
  fs::create_directories(artifacts);
  const std::string base = read_text(std::string(EARSHOT_SOURCE_DIR) + "/configs/roman.conf");
  const std::string good = artifacts + "/named.conf", bad = artifacts + "/badname.conf";
  const std::size_t at = base.find("origin: centroid");
  ASSERT_NE(at, std::string::npos);
  auto with_name = [&](const std::string& name) {
    std::string t = base;
    t.insert(at, "name: " + name + "\n  ");
    return t;
  };
  std::ofstream(good) << with_name("left_head-2");
  std::ofstream(bad) << with_name("left/head");
  const std::string bin = EARSHOT_BINARY;
  EXPECT_EQ(run_command(bin + " run --config " + good + " --print-config > " + artifacts + "/named.txt"), 0);
  EXPECT_NE(read_text(artifacts + "/named.txt").find("name: left_head-2"), std::string::npos);
  EXPECT_EQ(WEXITSTATUS(run_command(bin + " run --config " + bad + " --print-config 2> " + artifacts + "/bad.err")), 2);
  EXPECT_NE(read_text(artifacts + "/bad.err").find("array.name"), std::string::npos);
}

TEST(mqtt, broker_killed_and_restarted_mid_run) {
  REQUIRE_MQTT();
  const std::string input = scene(6);
  broker b("restart");
  served_run run(input, artifacts + "/restart", true, false, {"--mqtt", b.url(), "--mqtt-prefix", "robot/ears"});
  std::this_thread::sleep_for(1500ms);
  b.kill_now();
  std::this_thread::sleep_for(500ms);
  b.restart();
  ASSERT_TRUE(b.running());
  subscriber sub(b, "restart", {"robot/ears/frame", "robot/ears/end"});
  ASSERT_EQ(run.wait_exit(), 0) << run.err_text();
  ASSERT_TRUE(sub.wait_for("robot/ears/end", 10s));
  const auto end = last_of_type(run, "end");
  const auto frames = end["frames"].get<std::int64_t>();
  const auto delivered = end["mqtt_delivered_frames"].get<std::int64_t>();
  const auto dropped = end["mqtt_dropped_frames"].get<std::int64_t>();
  std::printf("frames %lld, delivered %lld, dropped %lld (lost %lld), reconnections %lld\n",
              static_cast<long long>(frames), static_cast<long long>(delivered), static_cast<long long>(dropped),
              static_cast<long long>(end["mqtt_lost_frames"].get<std::int64_t>()),
              static_cast<long long>(end["mqtt_reconnections"].get<std::int64_t>()));
  EXPECT_EQ(delivered + dropped, frames);
  EXPECT_GT(dropped, 0);
  EXPECT_GT(delivered, 0);
  EXPECT_GE(end["mqtt_reconnections"].get<int>(), 1);
  EXPECT_FALSE(sub.payloads("robot/ears/frame").empty());  // frames again after the reconnection
  const std::string err = run.err_text();
  const auto count = [&](const std::string& s) {
    std::size_t n = 0;
    for (std::size_t p = err.find(s); p != std::string::npos; p = err.find(s, p + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count("lost the connection to " + b.url()), 1u) << err;
  EXPECT_EQ(count("connected to " + b.url() + " again"), 1u) << err;
}

TEST(mqtt, refused_connection_and_malformed_urls) {
  REQUIRE_MQTT();
  const std::string input = scene(6);
  const std::string url = "mqtt://127.0.0.1:" + std::to_string(free_port());
  {
    fs::remove(artifacts + "/refused.jsonl");
    served_run run(input, artifacts + "/refused", false, false, {"--mqtt", url});
    EXPECT_EQ(run.wait_exit(), 1);
    EXPECT_NE(run.err_text().find(url), std::string::npos) << run.err_text();
    EXPECT_FALSE(fs::exists(artifacts + "/refused.jsonl")) << "no output file for a run that never started";
  }
  for (const std::string bad : {"http://x", "mqtt://", "mqtt://host:99999", "mqtt://host:12ab", "mqtt://h/path"}) {
    fs::remove(artifacts + "/malformed.jsonl");
    served_run run(input, artifacts + "/malformed", false, false, {"--mqtt", bad});
    EXPECT_EQ(run.wait_exit(), 2) << bad;
    EXPECT_NE(run.err_text().find("--mqtt"), std::string::npos) << run.err_text();
  }
}

TEST(mqtt, stalled_broker_never_slows_the_pipeline) {
  // A broker stopped with SIGSTOP keeps its connection open but reads nothing: the socket fills, the client
  // counts the broker as stalled and drops frames; the processing thread only ever copies lines into the queue.
  // The pipeline thread's CPU time per frame (pipeline_thread_cpu_ms_per_frame, measured by --serve's sink on
  // that thread alone, no viewer client) is compared with runs without MQTT: runs alternate, medians of three.
  REQUIRE_MQTT();
  const std::string input = scene(40);
  constexpr int pairs = 3;
  std::vector<double> base, stalled, enqueue;
  for (int i = 0; i < pairs; ++i) {
    {
      served_run r(input, artifacts + "/stall_base", false, true, {"--sector-maps"});
      ASSERT_TRUE(r.started()) << r.err_text();
      ASSERT_EQ(r.wait_exit(), 0) << r.err_text();
      base.push_back(r.stats()["pipeline_thread_cpu_ms_per_frame"].get<double>());
    }
    broker b("stall");
    served_run r(input, artifacts + "/stall_mqtt", false, true, {"--sector-maps", "--mqtt", b.url()});
    ASSERT_TRUE(r.started()) << r.err_text();
    b.signal(SIGSTOP);
    const auto t0 = std::chrono::steady_clock::now();
    while (r.alive() && std::chrono::steady_clock::now() - t0 < 90s) std::this_thread::sleep_for(50ms);
    const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_FALSE(r.alive()) << "the run did not end within 90 s with a stalled broker";
    EXPECT_EQ(r.exit_status(), 0) << r.err_text();
    const auto st = r.stats();
    const auto end = last_of_type(r, "end");
    stalled.push_back(st["pipeline_thread_cpu_ms_per_frame"].get<double>());
    enqueue.push_back(st["mqtt_enqueue_ms_per_frame"].get<double>());
    std::printf(
        "pair %d: thread cpu ms/frame %.4f (no MQTT) vs %.4f (stalled broker); enqueue %.4f ms/frame; run "
        "took %.1f s after the stop; frames %lld delivered %lld dropped %lld lost %lld\n",
        i, base.back(), stalled.back(), enqueue.back(), took_s,
        static_cast<long long>(end["frames"].get<std::int64_t>()),
        static_cast<long long>(end["mqtt_delivered_frames"].get<std::int64_t>()),
        static_cast<long long>(end["mqtt_dropped_frames"].get<std::int64_t>()),
        static_cast<long long>(end["mqtt_lost_frames"].get<std::int64_t>()));
    EXPECT_GT(end["mqtt_dropped_frames"].get<std::int64_t>(), 0);
    EXPECT_EQ(end["mqtt_delivered_frames"].get<std::int64_t>() + end["mqtt_dropped_frames"].get<std::int64_t>(),
              end["frames"].get<std::int64_t>());
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  const double m_base = median(base), m_stalled = median(stalled);
  std::printf("pipeline thread CPU per frame, medians: %.4f ms without MQTT, %.4f ms with a stalled broker (%.3fx)\n",
              m_base, m_stalled, m_stalled / m_base);
  // What the sink itself costs the thread is the copy into the queue (enqueue: measured 0.05-0.07 ms per frame
  // of ~1 ms). The thread's CPU time also grows while the MQTT threads serialise and write 9 kB per frame next to
  // it (on a two-thread machine they share a core and its caches): measured 1.1x-1.3x. The bound, 1.6x, leaves
  // margin for a loaded machine and still catches a pipeline that waits for the network (which costs a multiple).
  EXPECT_LT(m_stalled, 1.6 * m_base);
  EXPECT_LT(median(enqueue), 0.5);
}

}  // namespace
