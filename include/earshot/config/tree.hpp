// SPDX-License-Identifier: MIT
// The paper's brace syntax (docs/paper.md Fig. 2; docs/contracts.md) parsed into a tree, with the place of every
// entry kept for error messages. Grammar:
//   file    := entry*
//   entry   := NAME '{' entry* '}'  |  NAME ':' VALUE
//   VALUE   := a number, a bare word (letters, digits, _ - . / + and ,) or a "double-quoted string"
//   '#' starts a comment to the end of the line; newlines or spaces separate entries.
// Used for configs and simulator scenes. Not real-time code.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "earshot/core/error.hpp"

namespace earshot::config {

struct node {
  std::string name;
  bool is_block = false;
  std::string value;  ///< for key: value entries, the value text (quotes removed)
  int line = 0, column = 0;
  std::vector<node> children;            ///< for blocks, in file order
  int value_line = 0, value_column = 0;  ///< for key: value entries, where the value starts

  /// Children with this name (blocks and keys).
  std::vector<const node*> find_all(const std::string& child_name) const;
  /// The first child with this name, or nullptr.
  const node* find(const std::string& child_name) const;
};

/// Parses text; the root is an unnamed block. Throws input_error with every syntax problem found.
node parse_text(const std::string& text, const std::string& file_name);
/// Reads and parses a file. Throws input_error naming the file when it is missing or unreadable.
node parse_file(const std::string& path);

/// Levenshtein distance, for "did you mean" suggestions.
int edit_distance(const std::string& a, const std::string& b);
/// The candidate nearest to `word`, if any is close enough to be a plausible typo.
std::optional<std::string> nearest(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace earshot::config
