# Tests of the IS-900 protocol library (decoder, status record, clock, links, device, emulator,
# real-pty end to end). Registered from tests/CMakeLists.txt when posecast_is900 exists.
file(GLOB POSECAST_IS900_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
posecast_add_test(is900_test
  SOURCES ${POSECAST_IS900_TEST_SOURCES} ${PROJECT_SOURCE_DIR}/tests/core/alloc_counter_test.cc
  LIBS posecast::is900
  LABELS is900)
target_include_directories(is900_test PRIVATE ${PROJECT_SOURCE_DIR}/tests)

if(POSECAST_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(is900_bench ${PROJECT_SOURCE_DIR}/tests/bench/agent_is900_bench.cc)
  target_link_libraries(is900_bench PRIVATE posecast::is900 benchmark::benchmark
                        benchmark::benchmark_main)
endif()
