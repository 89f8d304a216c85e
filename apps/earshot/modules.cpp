// SPDX-License-Identifier: MIT
#include "modules.hpp"

#include <dlfcn.h>

#include <filesystem>
#include <system_error>

namespace earshot::cli {

std::string module_path(const std::string& name) {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::filesystem::path dir = ec ? std::filesystem::path(".") : exe.parent_path();
  return (dir / ("libearshot_" + name + ".so")).string();
}

const void* module_entry(const std::string& name, diagnostic where) {
  const std::string path = module_path(name);
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  const std::string symbol = "earshot_" + name + "_module";
  const void* entry = handle != nullptr ? dlsym(handle, symbol.c_str()) : nullptr;
  if (entry == nullptr) {
    const char* err = dlerror();
    const std::string why = err != nullptr ? err : "no " + symbol;
    where.message = "cannot load earshot's " + name + " module " + path + " (" + why +
                    "); it is built beside the earshot program (cmake --build BUILD_DIR builds it)";
    throw input_error(std::move(where));
  }
  return entry;
}

}  // namespace earshot::cli
