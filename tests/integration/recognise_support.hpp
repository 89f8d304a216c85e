// SPDX-License-Identifier: MIT
// The recogniser as a judge, shared by tests/integration/test_recognise.cpp (file runs) and test_jack.cpp (the live
// track ports): Debian's pocketsphinx_continuous with the en-us model and the command grammar of
// tests/separate_support.hpp, and sox to make its 16 kHz mono input.
#pragma once

#include <gtest/gtest.h>

#include <cctype>
#include <filesystem>
#include <string>

#include "separate_support.hpp"
#include "support.hpp"

namespace earshot::test {

inline const std::string model = "/usr/share/pocketsphinx/model/en-us";

inline std::string normalise(const std::string& text) {
  std::string out;
  bool space = false;
  for (char ch : text) {
    if (std::isalpha(static_cast<unsigned char>(ch))) {
      if (space && !out.empty()) out += ' ';
      out += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
      space = false;
    } else {
      space = true;
    }
  }
  return out;
}

/// The recogniser's hypothesis for a 16 kHz mono 16-bit WAV (every utterance's, joined).
inline std::string recognise(const std::string& dir, const std::string& wav) {
  const std::string gram = dir + "/cmd.gram";
  if (!std::filesystem::exists(gram)) write_file(gram, command_grammar());
  std::string out;
  run_command("pocketsphinx_continuous -infile '" + wav + "' -hmm " + model + "/en-us -jsgf '" + gram + "' -dict " +
                  model + "/cmudict-en-us.dict 2>/dev/null",
              &out);
  return normalise(out);
}

/// sox: channel `channel` (1-based) of `in` as 16 kHz mono 16-bit `out`.
inline void to_16k(const std::string& in, int channel, const std::string& out) {
  ASSERT_EQ(run_command("sox '" + in + "' -r 16000 -b 16 '" + out + "' remix " + std::to_string(channel) + " 2>&1"), 0)
      << in;
}

inline void require_tools() {
  ASSERT_EQ(run_command("command -v pocketsphinx_continuous >/dev/null && test -d " + model + "/en-us"), 0)
      << "pocketsphinx or its en-us model is missing: run scripts/setup.sh full (apt-get install pocketsphinx "
         "pocketsphinx-en-us)";
  ASSERT_EQ(run_command("command -v espeak-ng >/dev/null && command -v sox >/dev/null"), 0)
      << "espeak-ng or sox is missing: run scripts/setup.sh";
}

}  // namespace earshot::test
