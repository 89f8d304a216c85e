// SPDX-License-Identifier: MIT
// One collector for the problems found in one input file (configs, scenes, their syntax): every reader adds its
// diagnostics here and throws them together as one input_error. At most `limit` problems are kept, the first ones
// by place in the file, then one line "... and N more problems", so a garbage file gives a readable error, not
// millions of lines; values longer than 60 characters are shortened, and every value and message is escaped
// (printable: no control byte or invalid UTF-8 reaches a terminal). Not real-time code.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "earshot/core/error.hpp"

namespace earshot {

/// `text` made safe to print as part of one terminal line: control bytes (C0, DEL, and C1 code points) become
/// \n, \t, \r, \e or \xHH (\u00HH for C1), bytes that are not valid UTF-8 become \xHH; valid UTF-8 stays as it is.
/// Longer than max_chars bytes (after escaping): cut at a character boundary, "..." appended, max_chars in all. Every
/// value echoed in an error message goes through it (diagnostic::to_string, the CLI's failure messages).
std::string printable(std::string_view text, std::size_t max_chars = 200);

class diagnostics {
 public:
  static constexpr std::size_t default_limit = 50;
  static constexpr std::size_t max_value_chars = 60;
  static constexpr std::size_t max_message_chars = 1000;

  explicit diagnostics(std::string file, std::size_t limit = default_limit);

  const std::string& file() const noexcept { return file_; }
  /// Adds one problem; its `file` is set to this collector's file when empty.
  void add(diagnostic d);
  void add(int line, int column, std::string key_path, std::string value, std::string message);

  /// Problems added so far, kept or not.
  std::size_t count() const noexcept { return count_; }
  bool empty() const noexcept { return count_ == 0; }

  /// The kept problems in file order (by line and column; those without a line last, in the order added), plus
  /// the "... and N more problems" line when some were not kept. Leaves the collector empty.
  std::vector<diagnostic> take();
  /// Throws input_error with take() when any problem was added.
  void throw_if_any();

 private:
  struct kept {
    diagnostic problem;
    std::size_t order = 0;  ///< when it was added, for ties of place
  };
  std::string file_;
  std::size_t limit_;
  std::vector<kept> kept_;
  std::size_t count_ = 0;
};

}  // namespace earshot
