// SPDX-License-Identifier: MIT
// libFuzzer target: the JSON readers of `earshot eval` and `earshot plot` (io/run_reader.hpp): the input as a
// run's JSON Lines and as a truth file. Problems go to the problem list; nothing may throw, crash or leak, and
// every problem line must be escaped.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>

#include "earshot/io/run_reader.hpp"

namespace {

void check(earshot::io::problem_list& problems) {
  for (const auto& p : problems.take())
    for (char c : p.to_string())
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  {
    earshot::io::problem_list problems("fuzz.jsonl");
    std::istringstream in(text);
    (void)earshot::io::read_run(in, problems);
    check(problems);
  }
  {
    earshot::io::problem_list problems("fuzz.json");
    const auto j = earshot::io::parse_json(text, 0, "expected a truth", problems);
    if (j) (void)earshot::io::read_truth(*j, problems);
    check(problems);
  }
  return 0;
}
