find_package(nlohmann_json 3 REQUIRED)

file(GLOB POSECAST_CORE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*_test.cc)
posecast_add_test(core_test
  SOURCES ${POSECAST_CORE_TEST_SOURCES} core/test_util.cc
  LIBS posecast::core
  LABELS core)
target_include_directories(core_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

file(GLOB POSECAST_TOOLS_TEST_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/database_tools/*_test.cc)
if(POSECAST_TOOLS_TEST_SOURCES AND TARGET posecast-db)
  posecast_add_test(database_tools_test
    SOURCES ${POSECAST_TOOLS_TEST_SOURCES}
    LIBS posecast::core nlohmann_json::nlohmann_json
    LABELS tools)
  target_compile_definitions(database_tools_test PRIVATE
      POSECAST_DB_TOOL="$<TARGET_FILE:posecast-db>")
  add_dependencies(database_tools_test posecast-db)
endif()

if(POSECAST_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB POSECAST_CORE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/core_*.cc)
  add_executable(core_bench ${POSECAST_CORE_BENCH_SOURCES})
  target_link_libraries(core_bench PRIVATE posecast::core benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(core_bench PRIVATE POSECAST_SHARED_DATA="${POSECAST_SHARED_DATA}")
endif()
