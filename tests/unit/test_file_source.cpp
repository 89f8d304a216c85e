// SPDX-License-Identifier: MIT
// The audio file reader's rejections: each an input_error, and none keeps the file open (found by fuzz_audio:
// the libsndfile handle leaked whenever the constructor rejected a file it had opened).
#include <gtest/gtest.h>

#include <filesystem>

#include "earshot/capture/file_source.hpp"
#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"
#include "support.hpp"

using namespace earshot;

namespace {

std::size_t open_descriptors() {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator("/proc/self/fd")) ++n;
  return n;
}

}  // namespace

TEST(file_source, rejected_files_are_closed) {
  const auto dir = test::temp_dir("file-source-reject");
  const settings s = test::config("roman.conf");  // 6 microphones at 48 kHz
  sim::write_audio(dir + "/mono.wav", std::vector<float>(48000, 0.1f), 1, 48000);
  sim::write_audio(dir + "/rate.wav", std::vector<float>(6 * 44100, 0.1f), 6, 44100);
  sim::write_audio(dir + "/short.wav", std::vector<float>(6 * 1000, 0.1f), 6, 48000);
  const std::size_t before = open_descriptors();
  for (int k = 0; k < 100; ++k)
    for (const char* name : {"mono.wav", "rate.wav", "short.wav"}) {
      try {
        file_source f(dir + "/" + name, s, false);
        FAIL() << name << " was accepted";
      } catch (const input_error& e) {
        ASSERT_EQ(e.problems().size(), 1u);
        EXPECT_NE(e.problems()[0].file.find(name), std::string::npos);
      }
    }
  EXPECT_EQ(open_descriptors(), before) << "a rejected file stayed open";
}

TEST(file_source, a_directory_is_said_to_be_one) {
  const auto dir = test::temp_dir("file-source-dir");
  try {
    file_source f(dir, test::config("roman.conf"), false);
    FAIL() << "a directory was accepted";
  } catch (const input_error& e) {
    EXPECT_NE(e.problems()[0].message.find("is a directory"), std::string::npos) << e.what();
  }
}
