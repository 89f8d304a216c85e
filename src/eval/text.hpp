// SPDX-License-Identifier: MIT
// Text helpers shared by the eval tables (report.cpp, suite.cpp): printf-style number cells and padding.
#pragma once

#include <cstdio>
#include <string>

namespace earshot::eval::text {

inline std::string fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

inline std::string pad_left(const std::string& s, std::size_t width) {
  return s.size() >= width ? s : std::string(width - s.size(), ' ') + s;
}

inline std::string pad_right(const std::string& s, std::size_t width) {
  return s.size() >= width ? s : s + std::string(width - s.size(), ' ');
}

}  // namespace earshot::eval::text
