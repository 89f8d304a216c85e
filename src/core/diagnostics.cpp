// SPDX-License-Identifier: MIT
#include "earshot/core/diagnostics.hpp"

#include <algorithm>
#include <climits>
#include <tuple>
#include <utility>

namespace earshot {

namespace {

// File order: by line and column, problems without a line (a missing block, say) after those with one.
auto place(const diagnostic& d) { return std::pair(d.line > 0 ? d.line : INT_MAX, d.column); }

// The length of the valid UTF-8 sequence at s[i..), or 0 when it is not one (overlong, surrogate, > U+10FFFF,
// cut short).
std::size_t utf8_length(std::string_view s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned c = b(i);
  std::size_t n = 0;
  unsigned min = 0, cp = 0;
  if (c >= 0xC2 && c <= 0xDF)
    n = 2, min = 0x80, cp = c & 0x1F;
  else if (c >= 0xE0 && c <= 0xEF)
    n = 3, min = 0x800, cp = c & 0x0F;
  else if (c >= 0xF0 && c <= 0xF4)
    n = 4, min = 0x10000, cp = c & 0x07;
  else
    return 0;
  if (i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k) {
    if ((b(i + k) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (b(i + k) & 0x3F);
  }
  if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return n;
}

}  // namespace

std::string printable(std::string_view text, std::size_t max_chars) {
  static constexpr char hex[] = "0123456789abcdef";
  max_chars = std::max<std::size_t>(max_chars, 3);
  std::string out;
  out.reserve(std::min(text.size(), max_chars) + 8);
  std::size_t fits = 0;  // the longest prefix of `out`, at a character boundary, with room for "..."
  for (std::size_t i = 0; i < text.size();) {
    const auto c = static_cast<unsigned char>(text[i]);
    std::string piece;
    std::size_t used = 1;
    if (c == '\n')
      piece = "\\n";
    else if (c == '\t')
      piece = "\\t";
    else if (c == '\r')
      piece = "\\r";
    else if (c == 0x1B)
      piece = "\\e";
    else if (c < 0x20 || c == 0x7F)
      piece = {'\\', 'x', hex[c >> 4], hex[c & 15]};
    else if (c < 0x80)
      piece = std::string(1, static_cast<char>(c));
    else if (const std::size_t n = utf8_length(text, i); n == 0) {
      piece = {'\\', 'x', hex[c >> 4], hex[c & 15]};
    } else if (n == 2 && c == 0xC2 && static_cast<unsigned char>(text[i + 1]) < 0xA0) {  // U+0080..U+009F
      const auto d = static_cast<unsigned char>(text[i + 1]);
      piece = {'\\', 'u', '0', '0', hex[d >> 4], hex[d & 15]};
      used = 2;
    } else {
      piece = std::string(text.substr(i, n));
      used = n;
    }
    if (out.size() + piece.size() > max_chars) {  // cut: the longest whole-character prefix that leaves room for ...
      out.resize(fits);
      out += "...";
      return out;
    }
    out += piece;
    if (out.size() + 3 <= max_chars) fits = out.size();
    i += used;
  }
  return out;
}

diagnostics::diagnostics(std::string file, std::size_t limit)
    : file_(std::move(file)), limit_(std::max<std::size_t>(limit, 1)) {}

void diagnostics::add(diagnostic d) {
  if (d.file.empty()) d.file = file_;
  // Escaped and cut here already: a 2 MB garbage value is not kept 50 times over.
  d.value = printable(d.value, max_value_chars);
  d.message = printable(d.message, max_message_chars);
  const std::size_t order = count_++;
  if (kept_.size() < limit_) {
    kept_.push_back({std::move(d), order});
    return;
  }
  // Full: the new problem replaces the last kept one by place when it comes before it in the file, so the kept
  // ones are always the first `limit` of the file whatever order they were found in.
  const auto last = std::max_element(kept_.begin(), kept_.end(), [](const kept& a, const kept& b) {
    return std::tuple(place(a.problem), a.order) < std::tuple(place(b.problem), b.order);
  });
  if (place(d) < place(last->problem)) *last = {std::move(d), order};
}

void diagnostics::add(int line, int column, std::string key_path, std::string value, std::string message) {
  add(diagnostic{file_, line, column, std::move(key_path), std::move(value), std::move(message)});
}

std::vector<diagnostic> diagnostics::take() {
  std::sort(kept_.begin(), kept_.end(), [](const kept& a, const kept& b) {
    return std::tuple(place(a.problem), a.order) < std::tuple(place(b.problem), b.order);
  });
  std::vector<diagnostic> out;
  out.reserve(kept_.size() + 1);
  for (auto& k : kept_) out.push_back(std::move(k.problem));
  if (count_ > out.size())
    out.push_back({file_, 0, 0, {}, {}, "... and " + std::to_string(count_ - out.size()) + " more problems"});
  kept_.clear();
  count_ = 0;
  return out;
}

void diagnostics::throw_if_any() {
  if (!empty()) throw input_error(take());
}

}  // namespace earshot
