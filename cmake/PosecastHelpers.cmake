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

# posecast_add_test(NAME SOURCES ... LIBS ... LABELS ... [NO_DISCOVERY]): one GoogleTest binary in
# build/tests/, with the warning flags and the data folders (POSECAST_SHARED_DATA,
# POSECAST_TEST_DATA, POSECAST_BINARY_DIR); CTest discovers its tests and labels them LABELS.
# NO_DISCOVERY leaves that to posecast_discover_suites, for a binary whose suites carry
# different labels (e2e_test).
function(posecast_add_test name)
  cmake_parse_arguments(ARG "NO_DISCOVERY" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  posecast_target_defaults(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
      POSECAST_SHARED_DATA="${POSECAST_SHARED_DATA}"
      POSECAST_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data"
      POSECAST_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(NOT ARG_NO_DISCOVERY)
    include(GoogleTest)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_LIST ${name}_TESTS)
    _posecast_label_tests(${name}_TESTS "${ARG_LABELS}")
  endif()
endfunction()

# Gives every test of the discovered list LIST_VAR the labels LABELS. gtest_discover_tests'
# PROPERTIES cannot carry a list (LABELS a b becomes LABELS a and a property named b), so a
# script CTest includes after the discovered tests sets them.
function(_posecast_label_tests list_var labels)
  set(script "${CMAKE_CURRENT_BINARY_DIR}/${list_var}_labels.cmake")
  file(WRITE "${script}"
       "foreach(test IN LISTS ${list_var})\n"
       "  set_tests_properties(\"\${test}\" PROPERTIES LABELS \"${labels}\")\n"
       "endforeach()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${script}")
endfunction()

# posecast_discover_suites(NAME LABELS ... SUITES ...): CTest discovers the tests of NAME's
# GoogleTest suites SUITES (typed and value-parameterised instances included) and labels them
# LABELS. posecast_discover_suites(NAME LABELS ... OTHERS), called last, discovers every test of
# a suite no earlier call named, so that a suite added to a source file without a line here
# still runs (labelled LABELS only).
function(posecast_discover_suites name)
  cmake_parse_arguments(ARG "OTHERS" "" "LABELS;SUITES" ${ARGN})
  get_property(listed TARGET ${name} PROPERTY POSECAST_DISCOVERED_SUITES)
  list(LENGTH listed count)
  set(patterns "")
  if(ARG_OTHERS)
    foreach(suite ${listed})
      list(APPEND patterns "${suite}.*" "*/${suite}.*")
    endforeach()
    list(JOIN patterns ":" filter)
    set(filter "*-${filter}")
  else()
    foreach(suite ${ARG_SUITES})
      list(APPEND patterns "${suite}.*" "*/${suite}.*")
    endforeach()
    list(JOIN patterns ":" filter)
    set_property(TARGET ${name} APPEND PROPERTY POSECAST_DISCOVERED_SUITES ${ARG_SUITES})
  endif()
  include(GoogleTest)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "${filter}"
                       TEST_LIST ${name}_TESTS_${count})
  _posecast_label_tests(${name}_TESTS_${count} "${ARG_LABELS}")
endfunction()

# posecast_add_bench(NAME SOURCES ... LIBS ...): one Google Benchmark program in build/tests/, with
# the warning flags and POSECAST_SHARED_DATA (benchmarks over the real corpus skip without it).
function(posecast_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  posecast_target_defaults(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(${name} PRIVATE POSECAST_SHARED_DATA="${POSECAST_SHARED_DATA}")
endfunction()
