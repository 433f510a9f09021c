# Shared helpers for posecast targets.

set(POSECAST_WARNINGS -Wall -Wextra -Wpedantic -Wno-unused-parameter)
# CI (scripts/test.sh) turns warnings into errors for posecast's own targets; dependencies' headers
# are included as system headers and do not count.
option(POSECAST_WERROR "Treat warnings in posecast's own code as errors" OFF)
message(STATUS "posecast: POSECAST_WERROR=${POSECAST_WERROR}")
if(POSECAST_WERROR)
  list(APPEND POSECAST_WARNINGS -Werror)
endif()

# posecast_target_defaults(TARGET): the warning flags every posecast target compiles with.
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
