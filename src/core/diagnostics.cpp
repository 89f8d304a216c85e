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

}  // namespace

diagnostics::diagnostics(std::string file, std::size_t limit)
    : file_(std::move(file)), limit_(std::max<std::size_t>(limit, 1)) {}

void diagnostics::add(diagnostic d) {
  if (d.file.empty()) d.file = file_;
  if (d.value.size() > max_value_chars) d.value = d.value.substr(0, max_value_chars - 3) + "...";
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
