// SPDX-License-Identifier: MIT
// The optional outputs and the live source live in shared modules beside the program (docs/architecture.md
// "Modules"): libearshot_ros.so (--ros), libearshot_mqtt.so (--mqtt, `earshot fuse`), libearshot_jack.so (--jack,
// `earshot ports`). The program dlopen()s one only when its option is given, so that a file run loads none of
// roscpp, libmosquitto or libjack. Each module defines one table of factories, `earshot_<name>_module`, declared
// in the header of what it makes (run/ros_sink.hpp, run/mqtt_subscriber.hpp, capture/jack_source.hpp).
#pragma once

#include <string>

#include "earshot/core/error.hpp"

namespace earshot::cli {

/// The directory `libearshot_<name>.so` is looked for in: the directory of the running program (/proc/self/exe).
std::string module_path(const std::string& name);

/// The address of `earshot_<name>_module` in libearshot_<name>.so, loaded on first use (never unloaded: the sinks
/// and sources it makes run its code). Throws input_error with `where`'s file, key and value (the option that
/// asked for it), naming the path and the loader's message, when the module is missing or cannot be loaded.
const void* module_entry(const std::string& name, diagnostic where);

template <class Table>
const Table& load_module(const std::string& name, diagnostic where) {
  return *static_cast<const Table*>(module_entry(name, std::move(where)));
}

}  // namespace earshot::cli
