// SPDX-License-Identifier: MIT
// libFuzzer target: the brace-syntax reader (config/tree.hpp) and what reads its trees, the config schema
// (config/settings.hpp) and the scene reader (sim/scene.hpp). Any input must either parse or give an input_error
// whose every line is escaped (core/diagnostics.hpp printable): nothing else may escape, crash or leak.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "earshot/config/settings.hpp"
#include "earshot/config/tree.hpp"
#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"

namespace {

void check_printable(const earshot::input_error& e) {
  for (const auto& p : e.problems())
    for (char c : p.to_string())
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) std::abort();  // a raw control byte in a message
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  earshot::config::node root;
  try {
    root = earshot::config::parse_text(text, "fuzz.conf");
  } catch (const earshot::input_error& e) {
    check_printable(e);
    return 0;
  }
  try {
    (void)earshot::settings_from_tree(root, "fuzz.conf");
  } catch (const earshot::input_error& e) {
    check_printable(e);
  }
  try {
    (void)earshot::sim::scene_from_tree(root, "fuzz.scene");
  } catch (const earshot::input_error& e) {
    check_printable(e);
  }
  return 0;
}
