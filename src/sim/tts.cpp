// SPDX-License-Identifier: MIT
// Speech from espeak-ng for the simulator (signal: tts, docs/scene.md): the text goes to a temporary file, espeak-ng
// writes a WAV (22.05 kHz mono) next to it, and the WAV is read and resampled like signal: file. The program is
// started with posix_spawnp (no shell: the text is never interpreted), its stderr kept for the error message.
// Not real-time code.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"

extern char** environ;

namespace earshot::sim {

namespace {

/// A fresh private directory under the system's temporary directory, removed with its files at scope exit.
class temp_folder {
 public:
  temp_folder() {
    std::string pattern = (std::filesystem::temp_directory_path() / "earshot-tts-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr)
      throw runtime_failure("cannot create a temporary directory for espeak-ng: " + std::string(std::strerror(errno)));
    path_ = pattern;
  }
  ~temp_folder() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  temp_folder(const temp_folder&) = delete;
  temp_folder& operator=(const temp_folder&) = delete;
  std::string file(const char* name) const { return (std::filesystem::path(path_) / name).string(); }

 private:
  std::string path_;
};

std::string first_lines(const std::string& path) {
  std::ifstream f(path);
  std::string text, line;
  for (int i = 0; i < 3 && std::getline(f, line); ++i) text += (text.empty() ? "" : " / ") + line;
  return text;
}

}  // namespace

std::vector<float> tts_speech(const std::string& text, const std::string& voice, double words_per_minute,
                              double sample_rate_hz, const diagnostic& where) {
  auto fail = [&](const std::string& why) {
    diagnostic d = where;
    d.message = why;
    return input_error(std::move(d));
  };
  temp_folder dir;
  const std::string text_path = dir.file("text.txt"), wav_path = dir.file("speech.wav"),
                    err_path = dir.file("stderr.txt");
  {
    std::ofstream t(text_path);
    t << text << "\n";
    if (!t) throw runtime_failure("cannot write the text for espeak-ng to " + text_path);
  }
  const std::string speed = std::to_string(static_cast<int>(words_per_minute + 0.5));
  std::vector<std::string> args = {"espeak-ng", "-v", voice, "-s", speed, "-w", wav_path, "-f", text_path};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  pid_t pid = 0;
  const int spawn_error = posix_spawnp(&pid, "espeak-ng", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawn_error != 0)
    throw fail("cannot run espeak-ng (" + std::string(std::strerror(spawn_error)) +
               "); signal: tts needs the espeak-ng program on PATH (scripts/setup.sh installs Debian's espeak-ng)");
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw runtime_failure("waiting for espeak-ng failed: " + std::string(std::strerror(errno)));
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    const std::string err = first_lines(err_path);
    const std::string how = WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                                              : "killed by signal " + std::to_string(WTERMSIG(status));
    throw fail("espeak-ng failed (" + how + (err.empty() ? "" : ": " + err) + "); expected a voice espeak-ng knows (`espeak-ng --voices`) and plain text");
  }
  const std::string err = first_lines(err_path);
  std::vector<float> x;
  try {
    x = read_first_channel(wav_path, sample_rate_hz);
  } catch (const input_error&) {
    throw fail("espeak-ng wrote no readable audio" + (err.empty() ? std::string() : " (" + err + ")") +
               "; expected text with at least one word");
  }
  bool any = false;
  for (float v : x) any = any || v != 0.0f;
  if (!any) throw fail("espeak-ng produced silence" + (err.empty() ? std::string() : " (" + err + ")") + "; expected text with at least one word");
  return x;
}

}  // namespace earshot::sim
