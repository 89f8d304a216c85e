// SPDX-License-Identifier: MIT
#include "earshot/config/schema.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <string_view>

namespace earshot::config {

namespace {

constexpr std::size_t max_index_digits = 6;

bool all_digits(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::string join(const std::vector<std::string>& words) {
  std::string s;
  for (const auto& w : words) s += (s.empty() ? "" : ", ") + w;
  return s;
}

std::string where(const node& n) { return "line " + std::to_string(n.line) + ", column " + std::to_string(n.column); }

std::string in_scope(const std::string& path) { return path.empty() ? "at the top level" : "in " + path; }

std::string join_path(const std::string& parent, const std::string& name) {
  return parent.empty() ? name : parent + "." + name;
}

const char* kind_word(bool is_block) { return is_block ? "block" : "key"; }

// The index written after the last '_' of a name (leading zeros dropped), for suggestions such as
// "positon_2" -> "position_2"; nullopt without one.
std::optional<int> trailing_index(const std::string& name) {
  const auto underscore = name.find_last_of('_');
  if (underscore == std::string::npos) return std::nullopt;
  const std::string_view digits = std::string_view(name).substr(underscore + 1);
  if (!all_digits(digits) || digits.size() > max_index_digits) return std::nullopt;
  const int v = std::stoi(std::string(digits));
  return v >= 1 ? std::optional<int>(v) : std::nullopt;
}

}  // namespace

const node* checked_block::get(const std::string& name) const {
  const auto it = entries.find(name);
  return it == entries.end() ? nullptr : it->second;
}

bool checked_block::present(const std::string& name) const {
  return entries.count(name) != 0 || wrong_kind.count(name) != 0;
}

std::string checked_block::child_path(const std::string& name) const { return join_path(path, name); }

std::optional<int> numbered_index(const std::string& name, const std::string& prefix) {
  if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) return std::nullopt;
  const std::string_view rest = std::string_view(name).substr(prefix.size());
  if (!all_digits(rest) || rest.size() > max_index_digits || rest.front() == '0') return std::nullopt;
  return std::stoi(std::string(rest));
}

std::optional<double> parse_number(const std::string& text) {
  std::string_view s(text);
  if (s.size() > 1 && s.front() == '+' && s[1] != '-' && s[1] != '+') s.remove_prefix(1);
  if (s.empty()) return std::nullopt;
  double v = 0.0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

checked_block checker::absent(const std::string& path, const block_rule& rule) {
  static const node empty_block = [] {
    node n;
    n.is_block = true;
    return n;
  }();
  checked_block b;
  b.self = &empty_block;
  b.path = path;
  b.numbered.resize(rule.numbered.size());
  return b;
}

checked_block checker::check(const node& block, const std::string& path, const block_rule& rule) {
  checked_block b;
  b.self = &block;
  b.path = path;
  b.numbered.resize(rule.numbered.size());
  std::map<std::string, const node*> first_seen;
  for (const auto& c : block.children) {
    const std::string cpath = join_path(path, c.name);
    const auto named = [&](const std::vector<std::string>& names) {
      return std::find(names.begin(), names.end(), c.name) != names.end();
    };
    bool expect_block = false;
    std::map<int, const node*>* slot = nullptr;
    int index = 0;
    bool malformed = false;
    if (named(rule.keys) || named(rule.blocks)) {
      expect_block = named(rule.blocks);
    } else {
      for (std::size_t k = 0; k < rule.numbered.size() && slot == nullptr && !malformed; ++k) {
        const std::string& prefix = rule.numbered[k].prefix;
        if (c.name.size() <= prefix.size() || c.name.compare(0, prefix.size(), prefix) != 0) continue;
        const std::string rest = c.name.substr(prefix.size());
        if (!all_digits(rest) || rest.size() > max_index_digits) continue;
        const int value = std::stoi(rest);
        if (value == 0) {
          entry_error(c, cpath, "'" + c.name + "': numbering starts at 1");
          malformed = true;
        } else if (rest.front() == '0') {
          const std::string canonical = prefix + std::to_string(value);
          entry_error(c, cpath, "'" + c.name + "': numbered names have no leading zeros; write '" + canonical + "'");
          b.suggested.insert(canonical);
          malformed = true;
        } else {
          expect_block = rule.numbered[k].kind == entry_kind::block;
          slot = &b.numbered[k];
          index = value;
        }
      }
      if (malformed) continue;
      if (slot == nullptr) {
        if (auto near = unknown(c, path, rule)) b.suggested.insert(std::move(*near));
        continue;
      }
    }
    if (c.is_block != expect_block) {
      b.wrong_kind.insert(c.name);
      if (expect_block)
        entry_error(c, cpath, "'" + c.name + "' must be a block, " + c.name + "{ ... }, not a key with a value");
      else
        entry_error(c, cpath, "'" + c.name + "' is a key: write '" + c.name + ": VALUE', not a block");
      continue;
    }
    if (const auto it = first_seen.find(c.name); it != first_seen.end()) {
      entry_error(c, cpath,
                  std::string("duplicate ") + kind_word(c.is_block) + " '" + c.name + "' " + in_scope(path) +
                      " (first given at " + where(*it->second) + ")");
      continue;
    }
    first_seen[c.name] = &c;
    if (slot == nullptr)
      b.entries[c.name] = &c;
    else
      (*slot)[index] = &c;
  }
  return b;
}

std::optional<std::string> checker::unknown(const node& c, const std::string& path, const block_rule& rule) {
  std::vector<std::string> candidates, listed;
  for (const auto* names : {&rule.keys, &rule.blocks}) {
    candidates.insert(candidates.end(), names->begin(), names->end());
    listed.insert(listed.end(), names->begin(), names->end());
  }
  const auto own_index = trailing_index(c.name);
  for (const auto& n : rule.numbered) {
    for (int i = 1; i <= n.suggest_up_to; ++i) candidates.push_back(n.prefix + std::to_string(i));
    if (own_index && *own_index > n.suggest_up_to) candidates.push_back(n.prefix + std::to_string(*own_index));
    listed.push_back(n.prefix + "N");
  }
  std::string message = std::string("unknown ") + kind_word(c.is_block) + " '" + c.name + "' " + in_scope(path);
  const auto near = nearest(c.name, candidates);
  if (near)
    message += "; did you mean '" + *near + "'?";
  else
    message += "; known here: " + join(listed);
  entry_error(c, join_path(path, c.name), message);
  return near;
}

void checker::value_error(const node& key, const std::string& path, std::string message) {
  out_.add(key.value_line, key.value_column, path, key.value, std::move(message));
}

void checker::entry_error(const node& entry, const std::string& path, std::string message) {
  out_.add(entry.line, entry.column, path, entry.is_block ? std::string() : entry.value, std::move(message));
}

void checker::missing(const checked_block& b, const std::string& name, const std::string& expected) {
  missing_entry(b, name, "missing required key '" + name + "' " + in_scope(b.path) + "; expected " + expected);
}

void checker::missing_entry(const checked_block& b, const std::string& name, std::string message) {
  if (b.suggested.count(name) != 0) return;
  // Placed at the block that lacks it; an entry missing at the top level has no place in the file.
  const bool top = b.path.empty();
  out_.add(top ? 0 : b.self->line, top ? 0 : b.self->column, b.child_path(name), {}, std::move(message));
}

std::optional<double> checker::number_value(const node& key, const std::string& path, const std::string& expected,
                                            const std::function<bool(double)>& ok) {
  const auto v = parse_number(key.value);
  if (!v) {
    value_error(key, path, "not a number; expected " + expected);
    return std::nullopt;
  }
  if (!ok(*v)) {
    value_error(key, path, "out of range; expected " + expected);
    return std::nullopt;
  }
  return v;
}

bool checker::number(const checked_block& b, const std::string& name, double& out,
                     const std::function<bool(double)>& ok, const std::string& expected) {
  const node* n = b.get(name);
  if (n == nullptr) return !b.present(name);
  const auto v = number_value(*n, b.child_path(name), expected, ok);
  if (v) out = *v;
  return v.has_value();
}

bool checker::integer(const checked_block& b, const std::string& name, int& out, const std::function<bool(int)>& ok,
                      const std::string& expected) {
  const node* n = b.get(name);
  if (n == nullptr) return !b.present(name);
  const auto whole = [&](double v) { return std::floor(v) == v; };
  const auto v = number_value(*n, b.child_path(name), expected, [](double) { return true; });
  if (!v) return false;
  if (!whole(*v)) {
    value_error(*n, b.child_path(name), "not an integer; expected " + expected);
    return false;
  }
  if (std::fabs(*v) > 1e9 || !ok(static_cast<int>(*v))) {
    value_error(*n, b.child_path(name), "out of range; expected " + expected);
    return false;
  }
  out = static_cast<int>(*v);
  return true;
}

bool checker::choice(const checked_block& b, const std::string& name, const std::vector<std::string>& options,
                     int& index) {
  const node* n = b.get(name);
  if (n == nullptr) return !b.present(name);
  const auto it = std::find(options.begin(), options.end(), n->value);
  if (it != options.end()) {
    index = static_cast<int>(it - options.begin());
    return true;
  }
  std::string message = "expected one of: " + join(options);
  if (const auto near = nearest(n->value, options)) message += "; did you mean '" + *near + "'?";
  value_error(*n, b.child_path(name), message);
  return false;
}

}  // namespace earshot::config
