# SPDX-License-Identifier: MIT
find_package(GTest REQUIRED)
include(GoogleTest)

# Measured responses of a real array (docs/realdata.md). Their terms keep them out of the repository, so the
# tests find them here: EARSHOT_REALDATA (cache or environment), else ../shared/realdata beside the checkout.
set(EARSHOT_REALDATA "$ENV{EARSHOT_REALDATA}" CACHE PATH "folder that holds polimi-ula32-office/")
if(NOT EARSHOT_REALDATA)
  set(EARSHOT_REALDATA "${PROJECT_SOURCE_DIR}/../shared/realdata")
endif()

# One test program per layer; every TEST is visible to ctest through gtest_discover_tests.
foreach(layer unit property golden integration rt)
  file(GLOB layer_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*.cpp)
  if(layer_sources)
    add_executable(test_${layer} ${layer_sources})
    target_compile_options(test_${layer} PRIVATE ${EARSHOT_WARNINGS})
    target_include_directories(test_${layer} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(test_${layer} PRIVATE earshot_core GTest::gtest GTest::gtest_main)
    if(TARGET earshot_jack)
      target_link_libraries(test_${layer} PRIVATE earshot_jack)
    endif()
    if(TARGET earshot_mqtt_module)  # tests/integration/test_mqtt.cpp drives the binary's --mqtt
      target_compile_definitions(test_${layer} PRIVATE EARSHOT_HAVE_MQTT=1)
    endif()
    target_compile_definitions(test_${layer} PRIVATE
      EARSHOT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      EARSHOT_REALDATA_DIR="${EARSHOT_REALDATA}"
      EARSHOT_BINARY="$<TARGET_FILE:earshot>")
    add_dependencies(test_${layer} earshot ${EARSHOT_MODULES})  # the program and its modules (beside it)
    if(layer STREQUAL "integration")
      # Tests that compare the pipeline thread's CPU time with and without clients run alone (RUN_SERIAL): on
      # two cores, another test beside them (a headless Chromium, a render) inflates the thread's CPU time by
      # up to 50% in one run of a pair and not the other (CI, 2026-12-18: a pair ratio of 1.48 next to 1.06).
      set(serial_tests viewer_server.stalled_and_many_clients_do_not_slow_the_pipeline
                       mqtt.stalled_broker_never_slows_the_pipeline)
      list(JOIN serial_tests ":" serial_filter)
      gtest_discover_tests(test_${layer} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${serial_filter}"
                           PROPERTIES LABELS ${layer})
      foreach(t ${serial_tests})
        add_test(NAME ${t} COMMAND test_${layer} --gtest_filter=${t})
        # Passes only when that one test ran and passed (a renamed test would otherwise match nothing and pass).
        set_tests_properties(${t} PROPERTIES LABELS ${layer} RUN_SERIAL TRUE
                             PASS_REGULAR_EXPRESSION "\\[  PASSED  \\] 1 test\\.")
      endforeach()
    else()
      gtest_discover_tests(test_${layer} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${layer})
    endif()
  endif()
endforeach()

# The JACK test client (tests/tools/jack_player.cpp): plays a WAV into earshot's inputs and checks its outputs.
if(TARGET earshot_jack)
  add_executable(jack_player tools/jack_player.cpp)
  target_compile_options(jack_player PRIVATE ${EARSHOT_WARNINGS})
  target_link_libraries(jack_player PRIVATE PkgConfig::JACK PkgConfig::SNDFILE)
  if(TARGET test_integration)
    add_dependencies(test_integration jack_player)
    target_compile_definitions(test_integration PRIVATE EARSHOT_JACK_PLAYER="$<TARGET_FILE:jack_player>")
  endif()
endif()

# The SPSC ring's tests again under ThreadSanitizer (the ring is header-only, so no library is rebuilt), when the
# compiler can build with -fsanitize=thread and no other sanitizer is on.
if(NOT EARSHOT_SANITIZE AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/rt/test_ring.cpp)
  include(CheckCXXSourceCompiles)
  set(CMAKE_REQUIRED_FLAGS -fsanitize=thread)
  set(CMAKE_REQUIRED_LINK_OPTIONS -fsanitize=thread)
  check_cxx_source_compiles("#include <atomic>\nint main() { std::atomic<int> a{0}; return a.load(); }"
                            EARSHOT_TSAN_WORKS)
  unset(CMAKE_REQUIRED_FLAGS)
  unset(CMAKE_REQUIRED_LINK_OPTIONS)
  if(EARSHOT_TSAN_WORKS)
    add_executable(test_rt_tsan rt/test_ring.cpp)
    target_compile_options(test_rt_tsan PRIVATE ${EARSHOT_WARNINGS} -fsanitize=thread -g -O1)
    target_link_options(test_rt_tsan PRIVATE -fsanitize=thread)
    target_include_directories(test_rt_tsan PRIVATE ${PROJECT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(test_rt_tsan PRIVATE GTest::gtest GTest::gtest_main Threads::Threads)
    gtest_discover_tests(test_rt_tsan DISCOVERY_TIMEOUT 60 TEST_SUFFIX .tsan PROPERTIES LABELS rt
                         ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1")
  endif()
endif()

# What `earshot run` writes, byte for byte apart from its timing fields, for the demo and the project's scenes,
# against the digests recorded in tests/golden/output_digests.txt (scripts/output_digest.sh): a change that
# means to restructure the code, not change its results, keeps them. Not in the sanitizer build: its
# RelWithDebInfo code may round differently, and the digests are of the Release build's output.
if(NOT EARSHOT_SANITIZE)
  add_test(NAME golden.output_digests
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/output_digest.sh $<TARGET_FILE:earshot>
                   ${CMAKE_CURRENT_BINARY_DIR}/output_digests --check
                   ${CMAKE_CURRENT_SOURCE_DIR}/golden/output_digests.txt)
  set_tests_properties(golden.output_digests PROPERTIES LABELS golden)
endif()

# The folders' include graph: each folder includes only folders below it (scripts/check_layers.sh).
add_test(NAME structure.layers COMMAND ${PROJECT_SOURCE_DIR}/scripts/check_layers.sh)
set_tests_properties(structure.layers PROPERTIES LABELS unit)

# The speech classifier's fitting tool (tests/tools/fit_speech.cpp; scripts/fit_speech.sh runs it, `make test`
# does not): writes src/speech/speech_weights.hpp.
add_executable(fit_speech tools/fit_speech.cpp)
target_compile_options(fit_speech PRIVATE ${EARSHOT_WARNINGS})
target_link_libraries(fit_speech PRIVATE earshot_core)
