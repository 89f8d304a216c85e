// SPDX-License-Identifier: MIT
#include "earshot/core/error.hpp"

#include "earshot/core/diagnostics.hpp"

namespace earshot {

std::string diagnostic::to_string() const {
  // Built with append(): GCC 12 warns falsely (-Wrestrict) on chains of operator+ with to_string.
  // Every part is escaped and cut (core/diagnostics.hpp printable): a file's bytes never reach the terminal raw.
  std::string s = file.empty() ? std::string("<input>") : printable(file, 300);
  if (line > 0) {
    s.append(":").append(std::to_string(line));
    if (column > 0) s.append(":").append(std::to_string(column));
  }
  s.append(": ");
  if (!key_path.empty()) {
    s.append(printable(key_path));
    if (!value.empty()) s.append(" = ").append(printable(value));
    s.append(": ");
  } else if (!value.empty()) {
    s.append("'").append(printable(value)).append("': ");
  }
  s.append(printable(message, 1000));
  return s;
}

namespace {
std::string join(const std::vector<diagnostic>& problems) {
  std::string s;
  for (const auto& p : problems) {
    if (!s.empty()) s += "\n";
    s += p.to_string();
  }
  return s;
}
}  // namespace

input_error::input_error(std::vector<diagnostic> problems)
    : std::runtime_error(join(problems)), problems_(std::move(problems)) {}

}  // namespace earshot
