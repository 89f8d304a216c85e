# SPDX-License-Identifier: MIT
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(bench_sources)
  add_executable(earshot_bench ${bench_sources})
  target_compile_options(earshot_bench PRIVATE ${EARSHOT_WARNINGS})
  target_link_libraries(earshot_bench PRIVATE earshot_core benchmark::benchmark)
  set_target_properties(earshot_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
endif()
