// SPDX-License-Identifier: MIT
// The one schema checker for everything written in the brace syntax (configs, scenes). A block_rule names the
// entries a block may hold (keys and blocks) and its numbered families (micro_N, position_N, source_N, ...);
// checker::check sorts a parsed block's children by it and reports unknown names (with the nearest known one),
// duplicates, keys written as blocks and the reverse, and malformed numbers of numbered names. Its typed readers
// (number, integer, choice) report values that are not numbers, not integers, out of range or not one of the
// allowed words. Every problem goes to one diagnostics collector, in one wording for configs and scenes.
//
// Numbered names: `PREFIX_N` with N a decimal integer >= 1 written without leading zeros (micro_2, not micro_02).
// A robot engineer reads micro_2 and micro_02 as the same microphone; accepting both would let one file name it
// twice in two spellings, and the program itself writes micro_2 (--print-config, truth ids). So micro_02 is an
// error that names the spelling to write, and micro_0 is an error ("numbering starts at 1").
// Not real-time code.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "earshot/config/tree.hpp"
#include "earshot/core/diagnostics.hpp"

namespace earshot::config {

enum class entry_kind { key, block };

/// A numbered family: PREFIX_1, PREFIX_2, ... (prefix written with its '_', e.g. "micro_").
struct numbered_rule {
  std::string prefix;
  entry_kind kind = entry_kind::block;
  int suggest_up_to = 1;  ///< PREFIX_1 ... PREFIX_this are offered as "did you mean" candidates
};

/// What a block may hold: each key (`name: value`) and block (`name{ ... }`) at most once, and numbered families.
struct block_rule {
  std::vector<std::string> keys;
  std::vector<std::string> blocks;
  std::vector<numbered_rule> numbered;
};

/// A block's children sorted by its rule (what checker::check returns).
struct checked_block {
  const node* self = nullptr;
  std::string path;                                  ///< key path of the block, "" for the file's top level
  std::map<std::string, const node*> entries;        ///< the entries of the rule that are present and well formed
  std::vector<std::map<int, const node*>> numbered;  ///< per numbered rule, in its order: N -> entry
  std::set<std::string> wrong_kind;                  ///< present, but a key where a block belongs or the reverse
  std::set<std::string> suggested;                   ///< offered for a misspelt name: its absence is not reported again

  const node* get(const std::string& name) const;
  /// Present at all (also when written as the wrong kind, which is already reported).
  bool present(const std::string& name) const;
  std::string child_path(const std::string& name) const;
};

/// N of a name PREFIX_N (N >= 1, digits, no leading zero); nullopt otherwise.
std::optional<int> numbered_index(const std::string& name, const std::string& prefix);
/// A number as the brace syntax writes it: decimal or exponent form, an optional leading '+', finite.
std::optional<double> parse_number(const std::string& text);

/// Range predicates for the readers; the `expected` text given with them says the same in words.
template <class T>
auto in_range(T lo, T hi) {
  return [lo, hi](T v) { return v >= lo && v <= hi; };
}
inline auto positive() {
  return [](double v) { return v > 0.0; };
}
inline auto at_least(double lo) {
  return [lo](double v) { return v >= lo; };
}
inline auto any_number() {
  return [](double) { return true; };
}

class checker {
 public:
  explicit checker(diagnostics& out) : out_(out) {}

  /// Sorts the children of `block` (at key path `path`) by `rule`, reporting every name the rule does not allow.
  checked_block check(const node& block, const std::string& path, const block_rule& rule);
  /// The checked form of an absent block: every entry absent, so every key takes its default.
  checked_block absent(const std::string& path, const block_rule& rule);

  /// Reports a problem with a key's value (placed at the value) or with an entry as a whole (placed at its name).
  void value_error(const node& key, const std::string& path, std::string message);
  void entry_error(const node& entry, const std::string& path, std::string message);
  /// A required key that is absent: "missing required key 'name' in PATH; expected WHAT" (unless a misspelt
  /// name was already offered for it).
  void missing(const checked_block& b, const std::string& name, const std::string& expected);
  /// A required entry that is absent, with a message of its own; placed at the block (line 0 at the top level).
  void missing_entry(const checked_block& b, const std::string& name, std::string message);

  /// The value of a key as a number passing `ok`; reports "not a number" / "out of range; expected ...".
  std::optional<double> number_value(const node& key, const std::string& path, const std::string& expected,
                                     const std::function<bool(double)>& ok = any_number());

  /// Optional number key of `b`: true when absent (out unchanged) or valid (out set); false when invalid.
  bool number(const checked_block& b, const std::string& name, double& out, const std::function<bool(double)>& ok,
              const std::string& expected);
  /// As number(), for a whole number (|v| <= 1e9; "not an integer" otherwise).
  bool integer(const checked_block& b, const std::string& name, int& out, const std::function<bool(int)>& ok,
               const std::string& expected);
  /// Optional word key out of `options`: sets index to its position; "expected one of: ..." otherwise.
  bool choice(const checked_block& b, const std::string& name, const std::vector<std::string>& options, int& index);
  /// As choice(), mapping each word to a value.
  template <class T>
  bool word(const checked_block& b, const std::string& name, const std::vector<std::pair<std::string, T>>& words,
            T& out) {
    std::vector<std::string> options;
    for (const auto& w : words) options.push_back(w.first);
    int index = -1;
    const bool ok = choice(b, name, options, index);
    if (ok && index >= 0) out = words[static_cast<std::size_t>(index)].second;
    return ok;
  }

 private:
  std::optional<std::string> unknown(const node& entry, const std::string& path, const block_rule& rule);

  diagnostics& out_;
};

}  // namespace earshot::config
