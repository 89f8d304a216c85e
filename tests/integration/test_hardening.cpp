// SPDX-License-Identifier: MIT
// The program against hostile or broken input and rough ends (issue 16): a named pipe with no writer or a
// stalled one ends on SIGTERM/SIGINT, an existing output survives a rejected input, kill -9 leaves only whole
// lines, decode errors are reported as such, echoed values are escaped and cut. Every file is made here.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <random>
#include <sstream>
#include <thread>

#include "earshot/core/diagnostics.hpp"
#include "earshot/sim/scene.hpp"
#include "net_support.hpp"
#include "support.hpp"

using namespace earshot;

namespace {

const std::string roman = test::source_path("configs/roman.conf");

// Starts `args` (args[0] the program) with stdout and stderr to `log`; returns its pid.
pid_t spawn(const std::vector<std::string>& args, const std::string& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// The exit code (128 + signal when killed), or -1 when it has not ended within timeout_s (it is then killed).
int wait_exit(pid_t pid, double timeout_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  int status = 0;
  while (std::chrono::steady_clock::now() < until) {
    if (::waitpid(pid, &status, WNOHANG) == pid)
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return -1;
}

bool running(pid_t pid) {
  int status = 0;
  return ::waitpid(pid, &status, WNOHANG) == 0;
}

// `seconds` of noise from one direction at 48 kHz, 6 channels (roman.conf), as a float WAV or 24-bit FLAC.
void write_audio_file(const std::string& path, double seconds) {
  std::vector<float> data = test::one_source_noise(seconds);
  for (float& v : data) v *= 0.25f;  // no clipping in the FLAC
  sim::write_audio(path, data, 6, 48000);
}

}  // namespace

TEST(hardening, a_fifo_without_a_writer_ends_on_sigterm_and_sigint_with_exit_0) {
  const auto dir = test::temp_dir("fifo-nowriter");
  const std::string fifo = dir + "/in.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (int sig : {SIGTERM, SIGINT}) {
    test::write_file(dir + "/out.jsonl", "precious\n");
    const pid_t pid = spawn({test::earshot_cmd(), "run", "--config", roman, "--input", fifo, "--output",
                             dir + "/out.jsonl", "--no-progress"},
                            dir + "/log");
    std::this_thread::sleep_for(std::chrono::milliseconds(700));
    ASSERT_TRUE(running(pid)) << "earshot did not wait for the writer: " << test::read_text(dir + "/log");
    ::kill(pid, sig);
    EXPECT_EQ(wait_exit(pid, 5.0), 0) << "signal " << sig << ": " << test::read_text(dir + "/log");
    EXPECT_NE(test::read_text(dir + "/log").find("named pipe"), std::string::npos) << test::read_text(dir + "/log");
    EXPECT_EQ(test::read_text(dir + "/out.jsonl"), "precious\n");  // nothing started, nothing touched
  }
}

TEST(hardening, a_fifo_is_read_as_a_stream_and_a_stalled_writer_ends_on_sigterm) {
  const auto dir = test::temp_dir("fifo-stream");
  write_audio_file(dir + "/in.wav", 2.0);
  const std::string bytes = test::read_text(dir + "/in.wav");
  const std::string fifo = dir + "/in.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  auto write_all = [](int fd, const char* p, std::size_t n) {
    while (n > 0) {
      const ssize_t w = ::write(fd, p, n);
      if (w <= 0) return false;
      p += w;
      n -= static_cast<std::size_t>(w);
    }
    return true;
  };

  // A writer that sends the whole file: the same 40 frames as from the file, reason end_of_input.
  pid_t pid = spawn({test::earshot_cmd(), "run", "--config", roman, "--input", fifo, "--output", dir + "/whole.jsonl",
                     "--no-progress"},
                    dir + "/log");
  int fd = ::open(fifo.c_str(), O_WRONLY);
  ASSERT_GE(fd, 0);
  ASSERT_TRUE(write_all(fd, bytes.data(), bytes.size()));
  ::close(fd);
  ASSERT_EQ(wait_exit(pid, 60.0), 0) << test::read_text(dir + "/log");
  auto lines = test::read_lines(dir + "/whole.jsonl");
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines.back()["reason"], "end_of_input");
  EXPECT_EQ(lines.back()["frames"].get<int>(), 40);

  // A writer that sends half and then holds the pipe open without writing: SIGTERM ends the run, interrupted.
  pid = spawn({test::earshot_cmd(), "run", "--config", roman, "--input", fifo, "--output", dir + "/half.jsonl",
               "--no-progress"},
              dir + "/log");
  fd = ::open(fifo.c_str(), O_WRONLY);
  ASSERT_GE(fd, 0);
  ASSERT_TRUE(write_all(fd, bytes.data(), bytes.size() / 2));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  ASSERT_TRUE(running(pid)) << test::read_text(dir + "/log");
  ::kill(pid, SIGTERM);
  const int code = wait_exit(pid, 5.0);
  ::close(fd);
  ASSERT_EQ(code, 0) << test::read_text(dir + "/log");
  lines = test::read_lines(dir + "/half.jsonl");
  ASSERT_GE(lines.size(), 3u);
  EXPECT_EQ(lines.back()["type"], "end");
  EXPECT_EQ(lines.back()["reason"], "interrupted");
  EXPECT_GE(lines.back()["frames"].get<int>(), 10);  // about 1 s of the 2 s arrived
  EXPECT_LE(lines.back()["frames"].get<int>(), 30);
}

TEST(hardening, an_existing_output_survives_a_rejected_input) {
  const auto dir = test::temp_dir("precious");
  test::write_file(dir + "/precious.jsonl", "keep me\n");
  sim::write_audio(dir + "/mono.wav", std::vector<float>(48000, 0.1f), 1, 48000);
  std::string out;
  EXPECT_EQ(test::run_command(test::earshot_cmd() + " run --config " + roman + " --input " + dir +
                                  "/mono.wav --output " + dir + "/precious.jsonl 2>&1",
                              &out),
            2);
  EXPECT_NE(out.find("1 channels"), std::string::npos) << out;
  EXPECT_EQ(test::read_text(dir + "/precious.jsonl"), "keep me\n");
  // A missing input and a directory as input leave it too; the directory is said to be one.
  EXPECT_EQ(test::run_command(test::earshot_cmd() + " run --config " + roman + " --input " + dir +
                                  "/nothing.wav --output " + dir + "/precious.jsonl 2>&1",
                              &out),
            2);
  EXPECT_EQ(test::run_command(test::earshot_cmd() + " run --config " + roman + " --input " + dir + " --output " + dir +
                                  "/precious.jsonl 2>&1",
                              &out),
            2);
  EXPECT_NE(out.find("is a directory"), std::string::npos) << out;
  EXPECT_EQ(out.find("not recognised"), std::string::npos) << out;
  EXPECT_EQ(test::read_text(dir + "/precious.jsonl"), "keep me\n");
}

TEST(hardening, kill_9_at_random_points_leaves_whole_lines_and_every_frame_before_it) {
  const auto dir = test::temp_dir("kill9");
  write_audio_file(dir + "/in.wav", 20.0);
  const std::vector<std::string> base = {test::earshot_cmd(), "run",           "--config",     roman,
                                         "--input",           dir + "/in.wav", "--no-progress"};
  // Whole runs, for reference: every killed run must hold a prefix of their lines. With sector maps the lines
  // (about 6 kB) cross the kernel's 4 kB pages; without, about 40 go into one stdio buffer's worth.
  auto whole_run = [&](bool maps, double* seconds) {
    auto args = base;
    if (maps) args.push_back("--sector-maps");
    args.insert(args.end(), {"--output", dir + "/full.jsonl"});
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(wait_exit(spawn(args, dir + "/log"), 120.0), 0) << test::read_text(dir + "/log");
    if (seconds) *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::vector<std::string> lines;
    std::ifstream in(dir + "/full.jsonl");
    for (std::string l; std::getline(in, l);) lines.push_back(l);
    return lines;
  };
  double full_s = 0;
  const std::vector<std::string> with_maps = whole_run(true, &full_s), plain = whole_run(false, nullptr);
  ASSERT_EQ(with_maps.size(), 402u);
  ASSERT_EQ(plain.size(), 402u);

  const unsigned seed = std::random_device{}();
  std::mt19937 rng(seed);
  SCOPED_TRACE("seed " + std::to_string(seed));
  int killed_mid_run = 0, cut_tails = 0;
  // Rounds until 10 kills have landed during a run (a kill drawn late in a fast run may come after its end),
  // 30 at the most.
  int round = 0;
  for (; killed_mid_run < 10 && round < 30; ++round) {
    // Even rounds flat out with sector maps, killed anywhere in the run; odd rounds paced at the audio's speed
    // (20 frames/s) with small lines, killed 0.5-2.5 s after the first line: then the frames made by the kill
    // are known, and each must be in the file.
    const bool paced = round % 2 == 1;
    const std::vector<std::string>& reference = paced ? plain : with_maps;
    auto args = base;
    args.push_back(paced ? "--realtime" : "--sector-maps");
    args.insert(args.end(), {"--output", dir + "/killed.jsonl"});
    std::filesystem::remove(dir + "/killed.jsonl");
    const double after_s =
        std::uniform_real_distribution<double>(paced ? 0.5 : 0.02, paced ? 2.5 : 0.8 * full_s)(rng);
    const pid_t pid = spawn(args, dir + "/log");
    auto t0 = std::chrono::steady_clock::now();
    if (paced) {  // the clock starts with the first line
      while (test::read_text(dir + "/killed.jsonl").empty() && running(pid))
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      t0 = std::chrono::steady_clock::now();
    }
    std::this_thread::sleep_until(t0 + std::chrono::duration<double>(after_s));
    killed_mid_run += running(pid);
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    const std::string text = test::read_text(dir + "/killed.jsonl");
    std::size_t i = 0, at = 0;
    bool ended = false;
    for (std::size_t eol; (eol = text.find('\n', at)) != std::string::npos; at = eol + 1, ++i) {
      const std::string l = text.substr(at, eol - at);
      ASSERT_LT(i, reference.size());
      const auto j = nlohmann::json::parse(l);  // each line parses
      if (j["type"] == "frame") {               // stats lines hold timings: their type must match, frames every byte
        EXPECT_EQ(j["frame"].get<std::size_t>(), i);
        ASSERT_EQ(l, reference[i]) << "round " << round << ": line " << i << " differs from the whole run's";
      } else {
        ASSERT_EQ(j["type"], nlohmann::json::parse(reference[i])["type"]) << "round " << round << ": line " << i;
      }
      ended = j["type"] == "end";
    }
    if (at < text.size()) {
      // A kill that lands inside the write() of a line crossing a page may stop it at the page boundary
      // (docs/output.md "Crash safety"): then only the last line is cut, and it is a piece of the right line.
      ++cut_tails;
      ASSERT_LT(i, reference.size());
      EXPECT_EQ(reference[i].compare(0, text.size() - at, text, at), 0) << "round " << round << ": a foreign tail";
    }
    if (ended) {
      EXPECT_EQ(i, reference.size()) << "round " << round << ": an end line before the last line";
    }
    if (paced) {
      // 1 + after_s / 0.05 frames had been made; 4 hops (0.2 s) of margin for a loaded machine. A 4 kB stdio
      // buffer held up to 6 of these lines back.
      EXPECT_GE(static_cast<double>(i), 1 + after_s / 0.05 - 4)
          << "round " << round << ": frames made before the kill are lost";
    }
  }
  std::printf("%d of %d kills landed during a run; %d cut last lines\n", killed_mid_run, round, cut_tails);
  EXPECT_GE(killed_mid_run, 10) << "too few kills landed during a run to test anything";
  EXPECT_LE(cut_tails, 1) << "cut last lines should be rare (a microsecond window per line)";
}

TEST(hardening, health_answers_under_a_flood_of_idle_connections) {
  const std::string wav = net_test::scene_audio(test::temp_dir("flood"), 60);
  ASSERT_FALSE(wav.empty()) << "earshot simulate failed";
  net_test::served_run run(wav, test::temp_dir("flood-run") + "/out", true);
  ASSERT_TRUE(run.started()) << run.err_text();
  const int port = run.port();
  // 256 idle connections (the limit), and a client that keeps reconnecting to take every slot that frees up.
  std::vector<int> idle;
  for (int i = 0; i < 256; ++i) idle.push_back(net_test::connect_to(port));
  std::atomic<bool> flooding{true};
  std::thread flood([&] {
    std::size_t k = 0;
    while (flooding.load()) {
      ::close(idle[k % idle.size()]);
      idle[k % idle.size()] = net_test::connect_to(port);
      ++k;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  int ok = 0;
  double worst_s = 0;
  for (int i = 0; i < 20; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    ok += net_test::get(port, "/health").status == 200;
    worst_s = std::max(worst_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  flooding.store(false);
  flood.join();
  for (int fd : idle) ::close(fd);
  EXPECT_EQ(ok, 20);
  EXPECT_LT(worst_s, 2.0) << "a /health request waited behind the idle connections";  // was: refused for ~6 s
  EXPECT_EQ(run.terminate(), 0) << run.err_text();
}

namespace {

// The lines of a run's output file, as text.
std::vector<std::string> text_lines(const std::string& path) {
  std::vector<std::string> v;
  std::ifstream in(path);
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

// Runs `earshot run` on `input`; returns the exit code, stderr in *err.
int run_on(const std::string& input, const std::string& output, std::string* err) {
  return test::run_command(test::earshot_cmd() + " run --config " + roman + " --no-progress --input " + input +
                               " --output " + output + " 2>&1 >/dev/null",
                           err);
}

// Checks a run that met broken data: exit 1, what is wrong on stderr, the frames before it kept (equal to the
// whole file's), then stats and an end line with reason input_error and a message.
void expect_input_error(const std::string& dir, const std::string& name, const std::string& said,
                        std::size_t min_frames) {
  SCOPED_TRACE(name);
  std::string err;
  EXPECT_EQ(run_on(dir + "/" + name, dir + "/" + name + ".jsonl", &err), 1) << err;
  EXPECT_NE(err.find(name), std::string::npos) << err;
  EXPECT_NE(err.find(said), std::string::npos) << err;
  const auto lines = text_lines(dir + "/" + name + ".jsonl");
  ASSERT_GE(lines.size(), 2u);
  const auto end = nlohmann::json::parse(lines.back());
  EXPECT_EQ(end["type"], "end");
  EXPECT_EQ(end["reason"], "input_error");
  EXPECT_NE(end.value("message", "").find(said), std::string::npos) << end.dump();
  EXPECT_EQ(nlohmann::json::parse(lines[lines.size() - 2])["type"], "stats");
  const std::size_t frames = lines.size() - 2;
  EXPECT_EQ(end["frames"].get<std::size_t>(), frames);
  EXPECT_GE(frames, min_frames);
  const std::string whole = name.substr(name.size() - 4) == "flac" ? "/whole.flac.jsonl" : "/whole.wav.jsonl";
  const auto reference = text_lines(dir + whole);
  ASSERT_GT(reference.size(), frames);
  for (std::size_t i = 0; i + 1 < frames; ++i) {  // the last may be a padded frame of what came
    ASSERT_EQ(lines[i], reference[i]) << "frame " << i;
  }
}

}  // namespace

TEST(hardening, decode_errors_and_files_cut_short_end_with_input_error_and_exit_1) {
  const auto dir = test::temp_dir("decode");
  write_audio_file(dir + "/whole.wav", 2.0);
  write_audio_file(dir + "/whole.flac", 2.0);
  std::string err;
  // The whole files end cleanly: 40 frames, end_of_input, exit 0.
  for (const char* name : {"whole.wav", "whole.flac"}) {
    ASSERT_EQ(run_on(dir + "/" + name, dir + "/" + name + ".jsonl", &err), 0) << err;
    const auto lines = text_lines(dir + "/" + name + ".jsonl");
    ASSERT_EQ(lines.size(), 42u);
    EXPECT_EQ(nlohmann::json::parse(lines.back())["reason"], "end_of_input");
  }
  const std::string wav = test::read_text(dir + "/whole.wav"), flac = test::read_text(dir + "/whole.flac");
  // A WAV cut in half (its header still announces the whole length).
  test::write_file(dir + "/half.wav", wav.substr(0, wav.size() / 2));
  expect_input_error(dir, "half.wav", "cut short", 15);
  // A whole WAV whose data chunk says it holds twice the data it has.
  {
    std::string w = wav;
    const std::size_t at = w.find("data");
    ASSERT_NE(at, std::string::npos);
    std::uint32_t size = 0;
    std::memcpy(&size, w.data() + at + 4, 4);
    size *= 2;
    std::memcpy(w.data() + at + 4, &size, 4);
    test::write_file(dir + "/claims.wav", w);
    expect_input_error(dir, "claims.wav", "cut short", 38);
  }
  // A FLAC cut in half, and one with 100 kB of garbage in its middle.
  test::write_file(dir + "/half.flac", flac.substr(0, flac.size() / 2));
  expect_input_error(dir, "half.flac", "decoding failed", 10);
  {
    std::string f = flac;
    std::mt19937 rng(3);
    for (std::size_t i = f.size() / 3; i < f.size() / 3 + 100000; ++i) f[i] = static_cast<char>(rng());
    test::write_file(dir + "/garbage.flac", f);
    expect_input_error(dir, "garbage.flac", "decoding failed", 5);
  }
}

namespace {

// True when every byte of `s` is printable ASCII, a newline, or part of valid UTF-8 above U+009F.
bool terminal_safe(const std::string& s) {
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c == '\n') continue;
    if (c < 0x20 || c == 0x7f) return false;
    if (c >= 0x80 && printable(s.substr(i, 4)).rfind("\\", 0) == 0) return false;  // invalid or C1
  }
  return true;
}

}  // namespace

TEST(hardening, echoed_values_are_escaped_and_cut_in_every_reader) {
  const auto dir = test::temp_dir("echo");
  const std::string evil = "\x1b]0;TITLE\x07\x1b[2J\xff\xfe";
  std::string err;
  // Configs: a quoted value with terminal escapes and invalid UTF-8, a key made of them, a value of 2 million
  // characters.
  const std::string base = test::read_text(test::source_path("configs/paper_only.conf"));
  const std::vector<std::string> evil_tails = {"\nfilter{ noise_reduction: \"" + evil + "\" }\n",
                                               "\nbogus_\xff\x1b[2J{ x: 1 }\n",
                                               "\nfilter{ noise_reduction: " + std::string(2000000, 'q') + " }\n"};
  for (std::size_t k = 0; k < evil_tails.size(); ++k) {
    SCOPED_TRACE("config " + std::to_string(k));
    test::write_file(dir + "/evil.conf", base + evil_tails[k]);
    EXPECT_EQ(test::run_command(test::earshot_cmd() + " run --config " + dir + "/evil.conf --print-config 2>&1", &err),
              2);
    EXPECT_TRUE(terminal_safe(err)) << printable(err, 4000);
    EXPECT_NE(err.find("evil.conf:"), std::string::npos) << printable(err, 4000);
    EXPECT_LT(err.size(), 4000u) << "long values are cut";
    for (std::size_t at = 0, eol; (eol = err.find('\n', at)) != std::string::npos; at = eol + 1)
      EXPECT_LE(eol - at, 1200u) << "one line per problem, each of bounded length";
    if (k == 0) {
      EXPECT_NE(err.find("\\e]0;TITLE\\x07\\e[2J\\xff\\xfe"), std::string::npos) << printable(err, 4000);
    }
  }
  // A scene.
  test::write_file(dir + "/evil.scene", "scene{\n  duration: 1\n  source_1{ signal: \"" + evil +
                                            "\" position_1{ x: 1 y: 0 z: 0 } }\n  " + std::string(500000, 'z') +
                                            "\x1b[2J: 1\n}\n");
  EXPECT_EQ(test::run_command(test::earshot_cmd() + " simulate --config " + roman + " --scene " + dir +
                                  "/evil.scene --output " + dir + "/o.wav --truth " + dir + "/t.json 2>&1",
                              &err),
            2);
  EXPECT_TRUE(terminal_safe(err)) << printable(err, 4000);
  EXPECT_NE(err.find("evil.scene:"), std::string::npos) << printable(err, 4000);
  EXPECT_LT(err.size(), 4000u);
  // eval and plot: a JSON syntax error is FILE:LINE:COL: what; escapes in an output line are not echoed raw.
  test::write_file(dir + "/truth.json", "{\n  \"sources\": [\n    {\"positions\": [}\n  ]\n}\n");
  test::write_file(dir + "/run.jsonl", "{\"type\":\"frame\",\"t\":\"" + evil + "\"}\n{\"type\": frame}\n");
  EXPECT_EQ(
      test::run_command(
          test::earshot_cmd() + " eval --truth " + dir + "/truth.json --estimates " + dir + "/run.jsonl 2>&1", &err),
      2);
  EXPECT_NE(err.find("truth.json:3:20: "), std::string::npos) << printable(err, 4000);
  EXPECT_EQ(err.find("[json.exception"), std::string::npos) << printable(err, 4000);
  EXPECT_TRUE(terminal_safe(err)) << printable(err, 4000);
  EXPECT_EQ(
      test::run_command(test::earshot_cmd() + " plot " + dir + "/run.jsonl --output " + dir + "/r.html 2>&1", &err), 2);
  EXPECT_NE(err.find("run.jsonl:2:"), std::string::npos) << printable(err, 4000);
  EXPECT_EQ(err.find("[json.exception"), std::string::npos) << printable(err, 4000);
  EXPECT_TRUE(terminal_safe(err)) << printable(err, 4000);
  // 1e400 in a truth file: exit 2 naming the file, in eval as in plot.
  test::write_file(dir + "/big.json", "{\"sources\": [{\"positions\": [{\"x\": 1e400, \"y\": 0, \"z\": 0}]}]}\n");
  test::write_file(dir + "/ok.jsonl", "{\"type\":\"frame\",\"frame\":0,\"t\":0.04,\"active\":false}\n");
  EXPECT_EQ(test::run_command(
                test::earshot_cmd() + " eval --truth " + dir + "/big.json --estimates " + dir + "/ok.jsonl 2>&1", &err),
            2)
      << err;
  EXPECT_NE(err.find("big.json"), std::string::npos) << err;
  EXPECT_EQ(test::run_command(test::earshot_cmd() + " plot " + dir + "/ok.jsonl --truth " + dir +
                                  "/big.json --output " + dir + "/r.html 2>&1",
                              &err),
            2)
      << err;
  EXPECT_NE(err.find("big.json"), std::string::npos) << err;
}
