# Shared helpers for posecast targets.

set(POSECAST_WARNINGS -Wall -Wextra -Wpedantic -Wno-unused-parameter)

# posecast_add_library(NAME ALIAS SOURCES... [DEPS ...])
function(posecast_target_defaults target)
  target_compile_options(${target} PRIVATE ${POSECAST_WARNINGS})
endfunction()

# posecast_add_test(NAME SOURCES ... LIBS ...): one GoogleTest binary, discovered by CTest.
function(posecast_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  posecast_target_defaults(${name})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
      POSECAST_SHARED_DATA="${POSECAST_SHARED_DATA}"
      POSECAST_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data"
      POSECAST_BINARY_DIR="${PROJECT_BINARY_DIR}")
  include(GoogleTest)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}")
endfunction()
