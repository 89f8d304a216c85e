// SPDX-License-Identifier: MIT
// `earshot run --ros` against a real ROS 1 master (rosmaster --core on a free loopback port) and real
// subscribers (`rostopic echo -p`, CSV): what arrives on the topics equals the JSON Lines file frame by frame
// (matched by stamp), the stamps are start + t, and a master that goes away mid-run costs the run nothing.
// Skipped when rosmaster/rostopic are not installed or the build has no ROS support.
// Artefacts (scene, outputs, subscriber CSVs, ROS_HOME) go to <build>/test-artifacts/ros/.
#include <cctype>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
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
using namespace net_test;

const std::string artifacts = fs::path(EARSHOT_BINARY).parent_path().string() + "/test-artifacts/ros";

bool have_ros_tools() { return run_command("command -v rosmaster >/dev/null && command -v rostopic >/dev/null") == 0; }

// `cmd` through /bin/sh -c exec (the pid is the program's own), stdout and stderr to `out`.
pid_t spawn(const std::string& cmd, const std::string& out) {
  const pid_t pid = fork();
  if (pid == 0) {
    if (!freopen(out.c_str(), "w", stdout) || dup2(fileno(stdout), STDERR_FILENO) < 0) _exit(127);
    execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

// Sends `sig`, then waits up to timeout_s; SIGKILL after that. Returns the exit status (128 + signal).
int stop(pid_t pid, int sig, double timeout_s = 5.0) {
  if (pid <= 0) return -1;
  ::kill(pid, sig);
  int st = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (waitpid(pid, &st, WNOHANG) != pid) {
    if (std::chrono::steady_clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      waitpid(pid, &st, 0);
      break;
    }
    std::this_thread::sleep_for(10ms);
  }
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

// A master of our own on a free loopback port; the environment (ROS_MASTER_URI, ROS_IP, ROS_HOME) points every
// child of this test at it.
class ros_master {
 public:
  explicit ros_master(const std::string& name) {
    port_ = free_port();
    const std::string home = artifacts + "/" + name + ".home";
    fs::create_directories(home);
    setenv("ROS_MASTER_URI", ("http://127.0.0.1:" + std::to_string(port_)).c_str(), 1);
    setenv("ROS_IP", "127.0.0.1", 1);
    unsetenv("ROS_HOSTNAME");
    setenv("ROS_HOME", home.c_str(), 1);
    setenv("PYTHONUNBUFFERED", "1", 1);  // the subscribers' CSV reaches the file as it comes
    pid_ = spawn("rosmaster --core -p " + std::to_string(port_), home + "/rosmaster.log");
    for (int i = 0; i < 150 && !up_; ++i) {
      up_ = run_command("rostopic list >/dev/null 2>&1") == 0;
      if (!up_) std::this_thread::sleep_for(100ms);
    }
  }
  ~ros_master() { kill(SIGTERM); }
  bool up() const { return up_; }
  void kill(int sig) {
    if (pid_ > 0) stop(pid_, sig);
    pid_ = -1;
  }

 private:
  int port_ = 0;
  pid_t pid_ = -1;
  bool up_ = false;
};

// One `rostopic echo -p TOPIC` row: the receipt time, then the message's fields, comma-separated.
std::vector<std::vector<std::string>> csv_rows(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream f(path);
  std::string l;
  while (std::getline(f, l)) {
    if (l.empty() || !std::isdigit(static_cast<unsigned char>(l[0]))) continue;  // the header, rostopic's warnings
    std::vector<std::string> row;
    std::stringstream ss(l);
    std::string cell;
    while (std::getline(ss, cell, ',')) row.push_back(cell);
    rows.push_back(row);
  }
  return rows;
}

// std_msgs/String rows: the JSON after the receipt time.
std::vector<nlohmann::json> json_rows(const std::string& path) {
  std::vector<nlohmann::json> rows;
  std::ifstream f(path);
  std::string l;
  while (std::getline(f, l))
    if (!l.empty() && std::isdigit(static_cast<unsigned char>(l[0])) && l.find(',') != std::string::npos)
      rows.push_back(nlohmann::json::parse(l.substr(l.find(',') + 1)));
  return rows;
}

// Waits for the run to end (up to timeout_s, then SIGTERM); its exit code.
int wait_run(served_run& run, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (run.alive() && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(20ms);
  return run.alive() ? run.terminate() + 1000 : run.exit_status();
}

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

TEST(ros, topics_match_the_output_file) {
  ASSERT_TRUE(have_ros_tools()) << "rosmaster/rostopic not installed (scripts/setup.sh full)";
  const std::string wav = scene_audio(artifacts, 6);
  ASSERT_FALSE(wav.empty()) << "earshot simulate failed";
  ros_master master("topics");
  ASSERT_TRUE(master.up()) << "rosmaster did not answer";
  const std::string ns = "/earshot/earshot", base = artifacts + "/topics";
  const pid_t peak_sub = spawn("rostopic echo -p " + ns + "/peak", base + ".peak.csv");
  const pid_t tracks_sub = spawn("rostopic echo -p " + ns + "/tracks", base + ".tracks.csv");
  const pid_t info_sub = spawn("rostopic echo -p " + ns + "/tracks_info", base + ".tracks_info.csv");
  std::this_thread::sleep_for(1500ms);  // the subscribers register with the master
  const std::int64_t before_ns = now_ns();
  served_run run(wav, base, true, false, {"--ros", "--ros-frame-id", "test_frame"});
  ASSERT_TRUE(run.started());
  const int code = wait_run(run, 60);
  const std::int64_t after_ns = now_ns();
  std::this_thread::sleep_for(500ms);
  for (pid_t p : {peak_sub, tracks_sub, info_sub}) stop(p, SIGINT);
  ASSERT_EQ(run.err_text().find("no ROS support"), std::string::npos) << "this build has no ROS support";
  ASSERT_EQ(code, 0) << run.err_text();

  // The file, by frame index.
  std::map<std::int64_t, nlohmann::json> frames;
  nlohmann::json end;
  for (const auto& j : run.lines()) {
    if (j["type"] == "frame") frames[j["frame"].get<std::int64_t>()] = j;
    if (j["type"] == "end") end = j;
  }
  ASSERT_GT(frames.size(), 100u);
  const double hop_s = frames[1]["t"].get<double>() - frames[0]["t"].get<double>();
  EXPECT_NEAR(hop_s, 0.05, 1e-9);
  EXPECT_EQ(end["ros_dropped_frames"], 0);
  EXPECT_EQ(end["ros_delivered_frames"], frames.size());
  EXPECT_EQ(end["ros_master_lost"], false);

  // tracks_info: the frame, its t and its stamp; the stamps' start is the same for every frame, and it is the
  // ROS (wall) time of the run's start.
  const auto info = json_rows(base + ".tracks_info.csv");
  ASSERT_GT(info.size(), 50u) << "tracks_info messages received";
  const std::int64_t start_ns =
      info[0]["stamp_ns"].get<std::int64_t>() - std::llround(info[0]["t"].get<double>() * 1e9);
  EXPECT_GT(start_ns, before_ns);
  EXPECT_LT(start_ns, after_ns);
  std::map<std::int64_t, const nlohmann::json*> info_by_stamp;
  int with_tracks = 0;
  for (const auto& j : info) {
    const std::int64_t k = j["frame"].get<std::int64_t>();
    ASSERT_TRUE(frames.count(k));
    EXPECT_EQ(j["t"], frames[k]["t"]);
    EXPECT_NEAR(static_cast<double>(j["stamp_ns"].get<std::int64_t>() - start_ns), j["t"].get<double>() * 1e9, 1.0);
    EXPECT_EQ(j["tracks"], frames[k]["tracks"]) << "frame " << k;
    info_by_stamp[j["stamp_ns"].get<std::int64_t>()] = &j;
    if (!j["tracks"].empty()) ++with_tracks;
  }
  EXPECT_GT(with_tracks, 50) << "the source is tracked";

  // The frame of a stamp: t = stamp - start.
  auto frame_at = [&](std::int64_t stamp_ns) -> const nlohmann::json* {
    const double t = static_cast<double>(stamp_ns - start_ns) * 1e-9;
    const auto k = static_cast<std::int64_t>(std::llround((t - frames[0]["t"].get<double>()) / hop_s));
    if (!frames.count(k) || std::abs(frames[k]["t"].get<double>() - t) > 1e-6) return nullptr;
    return &frames[k];
  };

  // peak (geometry_msgs/PointStamped): %time, seq, stamp, frame_id, x, y, z.
  const auto peaks = csv_rows(base + ".peak.csv");
  ASSERT_GT(peaks.size(), 50u) << "peak messages received";
  std::int64_t last_stamp = 0;
  for (const auto& row : peaks) {
    ASSERT_EQ(row.size(), 7u);
    EXPECT_EQ(row[3], "test_frame");
    const std::int64_t stamp = std::stoll(row[2]);
    if (last_stamp) {
      EXPECT_NEAR(static_cast<double>(stamp - last_stamp), hop_s * 1e9, 1.0) << "one hop apart";
    }
    last_stamp = stamp;
    const nlohmann::json* f = frame_at(stamp);
    ASSERT_NE(f, nullptr) << "stamp " << stamp << " is start + the t of a frame";
    EXPECT_EQ(std::stod(row[4]), (*f)["peak"]["x"].get<double>());
    EXPECT_EQ(std::stod(row[5]), (*f)["peak"]["y"].get<double>());
    EXPECT_EQ(std::stod(row[6]), (*f)["peak"]["z"].get<double>());
  }

  // tracks (geometry_msgs/PoseArray): %time, seq, stamp, frame_id, then x y z qx qy qz qw per track, in the
  // file's order (of id); the ids are tracks_info's of the same stamp.
  const auto tracks = csv_rows(base + ".tracks.csv");
  ASSERT_GT(tracks.size(), 50u) << "tracks messages received";
  int compared = 0;
  for (const auto& row : tracks) {
    ASSERT_GE(row.size(), 4u);
    EXPECT_EQ(row[3], "test_frame");
    const std::int64_t stamp = std::stoll(row[2]);
    const nlohmann::json* f = frame_at(stamp);
    ASSERT_NE(f, nullptr) << "stamp " << stamp;
    const nlohmann::json& ft = (*f)["tracks"];
    ASSERT_EQ((row.size() - 4) / 7, ft.size()) << "frame " << (*f)["frame"];
    for (std::size_t i = 0; i < ft.size(); ++i) {
      EXPECT_EQ(std::stod(row[4 + 7 * i]), ft[i]["x"].get<double>());
      EXPECT_EQ(std::stod(row[5 + 7 * i]), ft[i]["y"].get<double>());
      EXPECT_EQ(std::stod(row[6 + 7 * i]), ft[i]["z"].get<double>());
      // The orientation points at the track: its x axis rotated by the quaternion is the track's direction.
      const double qx = std::stod(row[7 + 7 * i]), qy = std::stod(row[8 + 7 * i]), qz = std::stod(row[9 + 7 * i]),
                   qw = std::stod(row[10 + 7 * i]);
      const double ax = 1 - 2 * (qy * qy + qz * qz), ay = 2 * (qx * qy + qw * qz), az = 2 * (qx * qz - qw * qy);
      const double d = ft[i]["distance"].get<double>();
      EXPECT_NEAR(ax, ft[i]["x"].get<double>() / d, 2e-3);
      EXPECT_NEAR(ay, ft[i]["y"].get<double>() / d, 2e-3);
      EXPECT_NEAR(az, ft[i]["z"].get<double>() / d, 2e-3);
    }
    if (const auto it = info_by_stamp.find(stamp); it != info_by_stamp.end()) {
      const nlohmann::json& it_tracks = (*it->second)["tracks"];
      ASSERT_EQ(it_tracks.size(), ft.size());
      for (std::size_t i = 0; i < ft.size(); ++i) EXPECT_EQ(it_tracks[i]["id"], ft[i]["id"]);
      if (!ft.empty()) ++compared;
    }
  }
  EXPECT_GT(compared, 50) << "frames with tracks on both topics";
}

TEST(ros, master_gone_mid_run_costs_the_run_nothing) {
  ASSERT_TRUE(have_ros_tools()) << "rosmaster/rostopic not installed (scripts/setup.sh full)";
  const std::string wav = scene_audio(artifacts, 6);
  ASSERT_FALSE(wav.empty()) << "earshot simulate failed";
  ros_master master("gone");
  ASSERT_TRUE(master.up()) << "rosmaster did not answer";
  const std::string base = artifacts + "/master_gone";
  served_run run(wav, base, true, false, {"--ros"});
  ASSERT_TRUE(run.started());
  std::this_thread::sleep_for(2500ms);
  master.kill(SIGKILL);
  const auto killed = std::chrono::steady_clock::now();
  const int code = wait_run(run, 30);
  ASSERT_EQ(run.err_text().find("no ROS support"), std::string::npos) << "this build has no ROS support";
  EXPECT_EQ(code, 0) << run.err_text();
  EXPECT_LT(std::chrono::steady_clock::now() - killed, 10s) << "the run ends at the end of its audio";
  std::vector<std::int64_t> ks;
  nlohmann::json end;
  for (const auto& j : run.lines()) {
    if (j["type"] == "frame") ks.push_back(j["frame"].get<std::int64_t>());
    if (j["type"] == "end") end = j;
  }
  ASSERT_FALSE(ks.empty());
  for (std::size_t i = 0; i < ks.size(); ++i) ASSERT_EQ(ks[i], static_cast<std::int64_t>(i)) << "every frame";
  EXPECT_GE(ks.size(), 120u) << "6 s at a 50 ms hop";
  ASSERT_TRUE(end.is_object()) << "the end line";
  EXPECT_EQ(end["reason"], "end_of_input");
  EXPECT_EQ(end["frames"], ks.size());
  EXPECT_EQ(end["ros_master_lost"], true);
  const std::string err = run.err_text();
  EXPECT_NE(err.find("no longer answers"), std::string::npos) << err;
  EXPECT_EQ(err.find("no longer answers"), err.rfind("no longer answers")) << "said once: " << err;
}

TEST(ros, no_master_is_a_failure_before_the_run) {
  ASSERT_TRUE(have_ros_tools()) << "rosmaster/rostopic not installed (scripts/setup.sh full)";
  const std::string wav = scene_audio(artifacts, 6);
  ASSERT_FALSE(wav.empty()) << "earshot simulate failed";
  setenv("ROS_MASTER_URI", ("http://127.0.0.1:" + std::to_string(free_port())).c_str(), 1);
  setenv("ROS_IP", "127.0.0.1", 1);
  setenv("ROS_HOME", artifacts.c_str(), 1);
  fs::remove(artifacts + "/no_master.jsonl");
  served_run run(wav, artifacts + "/no_master", false, false, {"--ros"});
  const int code = wait_run(run, 30);
  ASSERT_EQ(run.err_text().find("no ROS support"), std::string::npos) << "this build has no ROS support";
  EXPECT_EQ(code, 1) << run.err_text();
  EXPECT_NE(run.err_text().find("no ROS master answers at http://127.0.0.1:"), std::string::npos) << run.err_text();
  EXPECT_TRUE(run.lines().empty()) << "nothing written";
}

}  // namespace
