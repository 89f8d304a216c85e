# SPDX-License-Identifier: MIT
cmake_minimum_required(VERSION 3.20)
project(earshot VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(EARSHOT_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(EARSHOT_BENCH "Build the Google Benchmark programs" ON)
option(EARSHOT_FUZZ "Build only the library and the libFuzzer targets of fuzz/ (clang; docs/fuzzing.md)" OFF)

find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3F REQUIRED IMPORTED_TARGET fftw3f)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)
pkg_check_modules(JACK IMPORTED_TARGET jack)
pkg_check_modules(ROS IMPORTED_TARGET roscpp std_msgs geometry_msgs sensor_msgs)
pkg_check_modules(MOSQUITTO IMPORTED_TARGET libmosquitto)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

# -Wno-restrict: GCC 12 reports false -Wrestrict errors inside libstdc++ string concatenation at -O2/-O3
# (GCC bug 105329); every other warning stays an error.
set(EARSHOT_WARNINGS -Wall -Wextra -Werror -Wno-restrict)
if(EARSHOT_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "EARSHOT_FUZZ needs clang (libFuzzer): CXX=clang++-14 cmake -DEARSHOT_FUZZ=ON ...")
  endif()
  # Warnings stay errors in the g++ build (the one CI builds everything with); clang's own extra warnings (e.g.
  # -Wunused-private-field) are shown here, not fatal.
  set(EARSHOT_WARNINGS -Wall -Wextra)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined -g)
  add_link_options(-fsanitize=address,undefined)
endif()
if(EARSHOT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

file(GLOB_RECURSE EARSHOT_LIB_SOURCES CONFIGURE_DEPENDS src/*.cpp)
list(FILTER EARSHOT_LIB_SOURCES EXCLUDE REGEX "src/capture/jack_.*\\.cpp$")
list(FILTER EARSHOT_LIB_SOURCES EXCLUDE REGEX "src/(ros/.*|run/ros_sink)\\.cpp$")
list(FILTER EARSHOT_LIB_SOURCES EXCLUDE REGEX "src/run/mqtt_.*\\.cpp$")
add_library(earshot_core STATIC ${EARSHOT_LIB_SOURCES})
# The beamformer's per-pair loop (src/beam/srp.cpp pair_bins) and the noise reducer's phase normalisation
# (src/filter/noise_reducer.cpp) vectorise only without errno for sqrt.
set_source_files_properties(src/beam/srp.cpp src/filter/noise_reducer.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
target_include_directories(earshot_core PUBLIC include)
target_compile_options(earshot_core PRIVATE ${EARSHOT_WARNINGS})
target_link_libraries(earshot_core PUBLIC PkgConfig::FFTW3F PkgConfig::SNDFILE PkgConfig::SAMPLERATE
                      nlohmann_json::nlohmann_json Threads::Threads)

# The fuzz build: the library and fuzz/ only (no program, tests or benchmarks).
if(EARSHOT_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()

# The ROS, MQTT and JACK parts are shared modules beside the program, libearshot_<name>.so, which it dlopen()s
# only when their option is given (apps/earshot/modules.hpp; docs/architecture.md "Modules"): a file run loads
# none of roscpp (with boost, ICU, log4cxx), libmosquitto or libjack. A module takes earshot's own code from the
# program, which exports the earshot:: symbols (EARSHOT_EXPORTS below), and resolves everything when loaded
# (-z now: no lazy binding later, e.g. in the JACK callback).
set(EARSHOT_MODULES "")
function(earshot_module name)
  add_library(earshot_${name}_module MODULE ${ARGN})
  set_target_properties(earshot_${name}_module PROPERTIES OUTPUT_NAME earshot_${name}
                        LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  target_include_directories(earshot_${name}_module PRIVATE include)
  target_compile_options(earshot_${name}_module PRIVATE ${EARSHOT_WARNINGS})
  target_link_options(earshot_${name}_module PRIVATE -Wl,-z,now)
  target_link_libraries(earshot_${name}_module PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
  set(EARSHOT_MODULES ${EARSHOT_MODULES} earshot_${name}_module PARENT_SCOPE)
endfunction()

# Only the JACK source includes <jack/jack.h>; the core builds without an audio server. Its files are built into
# the module and, for the tests that drive capture_path, into a static library.
file(GLOB EARSHOT_JACK_SOURCES CONFIGURE_DEPENDS src/capture/jack_*.cpp)
if(JACK_FOUND AND EARSHOT_JACK_SOURCES)
  earshot_module(jack ${EARSHOT_JACK_SOURCES})
  target_link_libraries(earshot_jack_module PRIVATE PkgConfig::JACK)
  add_library(earshot_jack STATIC ${EARSHOT_JACK_SOURCES})
  target_compile_options(earshot_jack PRIVATE ${EARSHOT_WARNINGS})
  target_link_libraries(earshot_jack PUBLIC earshot_core PkgConfig::JACK)
  target_compile_definitions(earshot_jack PUBLIC EARSHOT_HAVE_JACK=1)
endif()

# ROS 1 output (--ros), only when roscpp and the message packages are found. The ROS headers do not compile as
# C++20: the node (src/ros) is a C++17 library behind a plain header; the sink (src/run/ros_sink.cpp) is C++20.
file(GLOB EARSHOT_ROS_NODE_SOURCES CONFIGURE_DEPENDS src/ros/*.cpp)
if(ROS_FOUND AND EARSHOT_ROS_NODE_SOURCES)
  add_library(earshot_ros_node STATIC ${EARSHOT_ROS_NODE_SOURCES})
  set_target_properties(earshot_ros_node PROPERTIES CXX_STANDARD 17 POSITION_INDEPENDENT_CODE ON)
  target_include_directories(earshot_ros_node PUBLIC include)
  target_compile_options(earshot_ros_node PRIVATE ${EARSHOT_WARNINGS})
  target_link_libraries(earshot_ros_node PRIVATE PkgConfig::ROS)
  earshot_module(ros src/run/ros_sink.cpp)
  target_link_libraries(earshot_ros_module PRIVATE earshot_ros_node)
endif()

# Only the MQTT output includes <mosquitto.h> (libmosquitto's C API); the core builds without it.
file(GLOB EARSHOT_MQTT_SOURCES CONFIGURE_DEPENDS src/run/mqtt_*.cpp)
if(MOSQUITTO_FOUND AND EARSHOT_MQTT_SOURCES)
  earshot_module(mqtt ${EARSHOT_MQTT_SOURCES})
  target_link_libraries(earshot_mqtt_module PRIVATE PkgConfig::MOSQUITTO)
endif()

# The embedded default configuration is configs/roman.conf, compiled in so `earshot demo` needs no files.
file(READ ${PROJECT_SOURCE_DIR}/configs/roman.conf EARSHOT_DEFAULT_CONF)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/configs/roman.conf)
configure_file(apps/earshot/default_config.hpp.in ${CMAKE_BINARY_DIR}/generated/earshot/default_config.hpp @ONLY)
# The page of `earshot plot` (viewer/plot_template.html and viewer/plot.js), compiled in likewise.
file(READ ${PROJECT_SOURCE_DIR}/viewer/plot_template.html EARSHOT_PLOT_HTML)
file(READ ${PROJECT_SOURCE_DIR}/viewer/plot.js EARSHOT_PLOT_JS)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/viewer/plot_template.html
             ${PROJECT_SOURCE_DIR}/viewer/plot.js)
configure_file(apps/earshot/plot_page.hpp.in ${CMAKE_BINARY_DIR}/generated/earshot/plot_page.hpp @ONLY)

file(GLOB EARSHOT_APP_SOURCES CONFIGURE_DEPENDS apps/earshot/*.cpp)
add_executable(earshot ${EARSHOT_APP_SOURCES})
target_include_directories(earshot PRIVATE ${CMAKE_BINARY_DIR}/generated)
# The viewer page and its npm packages (viewer/node_modules, installed by scripts/setup.sh), served by --serve.
target_compile_definitions(earshot PRIVATE EARSHOT_VIEWER_DIR="${PROJECT_SOURCE_DIR}/viewer")
target_compile_options(earshot PRIVATE ${EARSHOT_WARNINGS})
target_link_libraries(earshot PRIVATE $<LINK_LIBRARY:WHOLE_ARCHIVE,earshot_core> CLI11::CLI11)
# For the modules (apps/earshot/modules.hpp), the program exports earshot's own symbols
set(EARSHOT_EXPORTS ${CMAKE_BINARY_DIR}/generated/earshot_exports.list)
# (functions, constants, vtables and typeinfo in namespace earshot, by their mangled names), and holds all of the
# library (whole archive): also the parts only a module calls (e.g. queued_sink, hop_framer).
file(WRITE ${EARSHOT_EXPORTS} "{ _ZN7earshot*; _ZNK7earshot*; _ZTVN7earshot*; _ZTIN7earshot*; _ZTSN7earshot*; };\n")
target_link_options(earshot PRIVATE -Wl,--dynamic-list=${EARSHOT_EXPORTS})
foreach(m jack ros mqtt)
  if(TARGET earshot_${m}_module)
    string(TOUPPER ${m} M)
    target_compile_definitions(earshot PRIVATE EARSHOT_HAVE_${M}=1)
  endif()
endforeach()
if(EARSHOT_MODULES)
  add_dependencies(earshot ${EARSHOT_MODULES})  # `cmake --build --target earshot` builds them too
endif()
set_target_properties(earshot PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

enable_testing()
add_subdirectory(tests)
if(EARSHOT_BENCH)
  add_subdirectory(bench)
endif()
