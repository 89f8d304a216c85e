# SPDX-License-Identifier: MIT
# libFuzzer targets (docs/fuzzing.md): built only with -DEARSHOT_FUZZ=ON and clang (the top-level CMakeLists.txt
# then compiles the whole library with -fsanitize=fuzzer-no-link,address,undefined). `make fuzz-smoke` and
# `make fuzz` run them (scripts/fuzz.sh).
foreach(target brace json http audio)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_compile_options(fuzz_${target} PRIVATE ${EARSHOT_WARNINGS})
  target_link_libraries(fuzz_${target} PRIVATE earshot_core)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  set_target_properties(fuzz_${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endforeach()
target_compile_definitions(fuzz_http PRIVATE EARSHOT_VIEWER_DIR="${PROJECT_SOURCE_DIR}/viewer")
