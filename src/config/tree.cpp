// SPDX-License-Identifier: MIT
#include "earshot/config/tree.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include "earshot/core/diagnostics.hpp"

namespace earshot::config {

std::vector<const node*> node::find_all(const std::string& child_name) const {
  std::vector<const node*> out;
  for (const auto& c : children)
    if (c.name == child_name) out.push_back(&c);
  return out;
}

const node* node::find(const std::string& child_name) const {
  for (const auto& c : children)
    if (c.name == child_name) return &c;
  return nullptr;
}

namespace {

enum class token_kind { word, string, open_brace, close_brace, colon, end };

struct token {
  token_kind kind = token_kind::end;
  std::string text;
  int line = 0, column = 0;
};

bool is_word_char(char c) {
  const auto u = static_cast<unsigned char>(c);
  return std::isalnum(u) != 0 || c == '_' || c == '-' || c == '.' || c == '/' || c == '+' || c == ',';
}

bool is_name(const std::string& word) {
  if (word.empty()) return false;
  const auto first = static_cast<unsigned char>(word.front());
  if (std::isalpha(first) == 0 && word.front() != '_') return false;
  return std::all_of(word.begin(), word.end(),
                     [](char c) { return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_'; });
}

std::string describe(const token& t) {
  switch (t.kind) {
    case token_kind::word:
      return "'" + t.text + "'";
    case token_kind::string:
      return "the string \"" + t.text + "\"";
    case token_kind::open_brace:
      return "'{'";
    case token_kind::close_brace:
      return "'}'";
    case token_kind::colon:
      return "':'";
    case token_kind::end:
      return "the end of the file";
  }
  return "?";
}

class lexer {
 public:
  lexer(const std::string& text, const std::string& file, diagnostics& problems)
      : text_(text), file_(file), problems_(problems) {}

  std::vector<token> run() {
    std::vector<token> out;
    while (pos_ < text_.size()) {
      const char c = text_[pos_];
      if (c == '\n') {
        advance();
      } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
        advance();
      } else if (c == '#') {
        while (pos_ < text_.size() && text_[pos_] != '\n') advance();
      } else if (c == '{' || c == '}' || c == ':') {
        const auto kind = c == '{' ? token_kind::open_brace : c == '}' ? token_kind::close_brace : token_kind::colon;
        out.push_back({kind, std::string(1, c), line_, column_});
        advance();
      } else if (c == '"') {
        out.push_back(read_string());
      } else if (is_word_char(c)) {
        token t{token_kind::word, {}, line_, column_};
        while (pos_ < text_.size() && is_word_char(text_[pos_])) {
          t.text += text_[pos_];
          advance();
        }
        out.push_back(std::move(t));
      } else {
        report_bad_characters();
      }
    }
    out.push_back({token_kind::end, {}, line_, column_});
    return out;
  }

 private:
  void advance() {
    if (text_[pos_] == '\n') {
      ++line_;
      column_ = 1;
    } else {
      ++column_;
    }
    ++pos_;
  }

  token read_string() {
    token t{token_kind::string, {}, line_, column_};
    advance();  // opening quote
    while (pos_ < text_.size() && text_[pos_] != '"' && text_[pos_] != '\n') {
      t.text += text_[pos_];
      advance();
    }
    if (pos_ < text_.size() && text_[pos_] == '"') {
      advance();
    } else {
      problems_.add({file_,
                     t.line,
                     t.column,
                     {},
                     "\"" + t.text,
                     "unterminated string: a quoted value must end with '\"' on the same line"});
    }
    return t;
  }

  // One diagnostic for a run of characters that cannot start any token.
  void report_bad_characters() {
    const int line = line_, column = column_;
    std::string run;
    while (pos_ < text_.size()) {
      const char c = text_[pos_];
      if (std::isspace(static_cast<unsigned char>(c)) != 0 || is_word_char(c) || c == '{' || c == '}' || c == ':' ||
          c == '#' || c == '"')
        break;
      run += c;
      advance();
    }
    std::string message = "unexpected character";
    if (run.size() > 1) message += "s";
    if (run.find('=') != std::string::npos)
      message += "; write 'key: value', not 'key = value'";
    else if (run.find(';') != std::string::npos)
      message += "; entries are separated by spaces or newlines";
    else
      message += "; values with such characters must be \"quoted\"";
    problems_.add({file_, line, column, {}, run, message});
  }

  const std::string& text_;
  const std::string& file_;
  diagnostics& problems_;
  std::size_t pos_ = 0;
  int line_ = 1, column_ = 1;
};

class parser {
 public:
  static constexpr std::size_t max_depth = 64;

  parser(std::vector<token> tokens, const std::string& file, diagnostics& problems)
      : tokens_(std::move(tokens)), file_(file), problems_(problems) {}

  node run() {
    // Open blocks are kept on a stack of values and moved into their parent when closed, so no pointer into a
    // growing vector is ever held, and deep nesting cannot overflow the call stack.
    std::vector<node> open;
    open.push_back(node{});
    open.back().is_block = true;
    open.back().line = 1;
    open.back().column = 1;

    std::size_t i = 0;
    while (tokens_[i].kind != token_kind::end) {
      const token& t = tokens_[i];
      switch (t.kind) {
        case token_kind::word:
          i = entry(open, i);
          break;
        case token_kind::close_brace:
          if (open.size() == 1) {
            report(t, path_of(open, ""), "}", "unmatched '}': no block is open here");
          } else {
            close(open);
          }
          ++i;
          break;
        case token_kind::open_brace:
          report(t, path_of(open, ""), "{", "'{' without a block name before it (write name{ ... })");
          ++i;
          break;
        case token_kind::colon:
          report(t, path_of(open, ""), ":", "':' without a key name before it (write key: value)");
          ++i;
          break;
        case token_kind::string:
          report(t, path_of(open, ""), t.text, "expected a key or block name, found a quoted string");
          ++i;
          break;
        case token_kind::end:
          break;
      }
    }
    while (open.size() > 1) {
      const node& b = open.back();
      if (!too_deep_)
        problems_.add(
            {file_, b.line, b.column, path_of(open, ""), {}, "block '" + b.name + "' is never closed: missing '}'"});
      close(open);
    }
    return std::move(open.front());
  }

 private:
  // Parses one entry starting with the word at i; returns the index after it.
  std::size_t entry(std::vector<node>& open, std::size_t i) {
    const token& name = tokens_[i];
    const token& next = tokens_[i + 1];
    auto path = [&] { return path_of(open, name.text); };
    if (!is_name(name.text)) {
      if (next.kind == token_kind::open_brace || next.kind == token_kind::colon) {
        report(name, path(), name.text,
               "invalid name: names start with a letter or '_' and hold letters, digits and '_'");
        // Parse on as if the name were valid, to keep later diagnostics meaningful.
      } else {
        report(name, path_of(open, ""), name.text, "expected a key or block name here");
        return i + 1;
      }
    }
    if (next.kind == token_kind::open_brace) {
      if (open.size() > max_depth) {
        report(name, {}, name.text,
               "blocks nested more than " + std::to_string(max_depth) + " deep; the rest of the file is not read");
        too_deep_ = true;
        return tokens_.size() - 1;  // the end token
      }
      node b;
      b.name = name.text;
      b.is_block = true;
      b.line = name.line;
      b.column = name.column;
      open.push_back(std::move(b));
      return i + 2;
    }
    if (next.kind == token_kind::colon) {
      const token& v = tokens_[i + 2];
      const token& after = tokens_[i + 3 < tokens_.size() ? i + 3 : tokens_.size() - 1];
      const bool is_value = (v.kind == token_kind::word || v.kind == token_kind::string) && v.line == next.line;
      // `posx: posy: 1` or `posx: micro_2{`: the word after ':' is the next entry's name, not a value.
      const bool looks_like_name =
          v.kind == token_kind::word && (after.kind == token_kind::colon || after.kind == token_kind::open_brace);
      if (is_value && !looks_like_name) {
        add_key(open, name, v);
        return i + 3;
      }
      report(name, path(), {}, "missing value after '" + name.text + ":' (the value must be on the same line)");
      return i + 2;
    }
    if ((next.kind == token_kind::word || next.kind == token_kind::string) && next.line == name.line) {
      report(name, path(), next.text, "missing ':' between '" + name.text + "' and its value");
      add_key(open, name, next);
      return i + 2;
    }
    report(name, path(), {},
           "expected ':' (key: value) or '{' (block) after '" + name.text + "', found " + describe(next));
    return i + 1;
  }

  static void add_key(std::vector<node>& open, const token& name, const token& value) {
    node k;
    k.name = name.text;
    k.value = value.text;
    k.line = name.line;
    k.column = name.column;
    k.value_line = value.line;
    k.value_column = value.column;
    open.back().children.push_back(std::move(k));
  }

  static void close(std::vector<node>& open) {
    node b = std::move(open.back());
    open.pop_back();
    open.back().children.push_back(std::move(b));
  }

  static std::string path_of(const std::vector<node>& open, const std::string& leaf) {
    std::string p;
    for (std::size_t k = 1; k < open.size(); ++k) {
      if (!p.empty()) p += '.';
      p += open[k].name;
    }
    if (!leaf.empty()) {
      if (!p.empty()) p += '.';
      p += leaf;
    }
    return p;
  }

  void report(const token& at, std::string path, std::string value, std::string message) {
    problems_.add({file_, at.line, at.column, std::move(path), std::move(value), std::move(message)});
  }

  std::vector<token> tokens_;
  const std::string& file_;
  diagnostics& problems_;
  bool too_deep_ = false;
};

char lower(char c) { return static_cast<char>(std::tolower(static_cast<unsigned char>(c))); }

}  // namespace

node parse_text(const std::string& text, const std::string& file_name) {
  diagnostics problems(file_name);
  auto tokens = lexer(text, file_name, problems).run();
  node root = parser(std::move(tokens), file_name, problems).run();
  problems.throw_if_any();
  return root;
}

node parse_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw input_error(diagnostic{path, 0, 0, {}, {}, "cannot read: it is a directory, not a file"});
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    std::string why = err != 0 ? std::strerror(err) : "cannot open";
    throw input_error(diagnostic{path, 0, 0, {}, {}, "cannot open file: " + why});
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw input_error(diagnostic{path, 0, 0, {}, {}, "error while reading the file"});
  return parse_text(text.str(), path);
}

int edit_distance(const std::string& a, const std::string& b) {
  // Two-row dynamic programme over insertions, deletions and substitutions.
  std::vector<int> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = static_cast<int>(j);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = static_cast<int>(i);
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const int substitution = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, substitution});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::optional<std::string> nearest(const std::string& word, const std::vector<std::string>& candidates) {
  // Case differences are free ("posX" -> "posx"); beyond that allow about one edit per three letters.
  std::string w(word.size(), ' ');
  std::transform(word.begin(), word.end(), w.begin(), lower);
  std::optional<std::string> best;
  int best_distance = 0;
  for (const auto& c : candidates) {
    std::string lc(c.size(), ' ');
    std::transform(c.begin(), c.end(), lc.begin(), lower);
    const int d = edit_distance(w, lc);
    const int longest = static_cast<int>(std::max(w.size(), lc.size()));
    const int allowed = std::max(2, static_cast<int>(w.size()) / 3);
    if (d > allowed || d >= longest) continue;
    if (!best || d < best_distance) {
      best = c;
      best_distance = d;
    }
  }
  return best;
}

}  // namespace earshot::config
