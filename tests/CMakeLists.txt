# SPDX-License-Identifier: MIT
find_package(GTest REQUIRED)
include(GoogleTest)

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
    target_compile_definitions(test_${layer} PRIVATE
      EARSHOT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      EARSHOT_BINARY="$<TARGET_FILE:earshot>")
    add_dependencies(test_${layer} earshot)
    gtest_discover_tests(test_${layer} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${layer})
  endif()
endforeach()
