// SPDX-License-Identifier: MIT
// Typed errors. The library never prints or exits: it throws these, and the CLI prints them and picks the exit
// code (2 for usage, config and input-file errors, 1 for runtime failures).
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace earshot {

/// One problem found in a file: where it is, which key, which value, and what was expected.
struct diagnostic {
  std::string file;      ///< path as given
  int line = 0;          ///< 1-based; 0 when the problem has no single place (e.g. a missing key)
  int column = 0;        ///< 1-based; 0 when unknown
  std::string key_path;  ///< e.g. "jack.micro_4.posy"
  std::string value;     ///< the offending value as written, may be empty
  std::string message;   ///< what is wrong and what was expected

  /// "file:line:column: key_path = value: message"
  std::string to_string() const;
};

/// A config, scene or input file is unusable. Carries every problem found, not just the first (readers of the
/// brace syntax collect them with earshot::diagnostics, core/diagnostics.hpp, which caps the list).
class input_error : public std::runtime_error {
 public:
  explicit input_error(std::vector<diagnostic> problems);
  explicit input_error(diagnostic problem) : input_error(std::vector<diagnostic>{std::move(problem)}) {}
  const std::vector<diagnostic>& problems() const noexcept { return problems_; }

 private:
  std::vector<diagnostic> problems_;
};

/// Something failed while running (audio server gone, output unwritable).
class runtime_failure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A stop request (SIGINT/SIGTERM) arrived before the run could start (e.g. a named pipe with no writer yet):
/// nothing was written; the CLI exits 0 as for any handled signal.
class interrupted : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace earshot
