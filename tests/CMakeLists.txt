find_package(nlohmann_json 3 REQUIRED)

file(GLOB POSECAST_CORE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*_test.cc)
posecast_add_test(core_test
  SOURCES ${POSECAST_CORE_TEST_SOURCES} core/test_util.cc
  LIBS posecast::core ZLIB::ZLIB
  LABELS core)
target_include_directories(core_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

file(GLOB POSECAST_TOOLS_TEST_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/database_tools/*_test.cc)
if(POSECAST_TOOLS_TEST_SOURCES AND TARGET posecast-db)
  posecast_add_test(database_tools_test
    SOURCES ${POSECAST_TOOLS_TEST_SOURCES}
    LIBS posecast::dbtools posecast::core posecast::is900 nlohmann_json::nlohmann_json
    LABELS tools)
  target_compile_definitions(database_tools_test PRIVATE
      POSECAST_DB_TOOL="$<TARGET_FILE:posecast-db>" POSECAST_CPU_LEVEL="${POSECAST_CPU_LEVEL}")
  add_dependencies(database_tools_test posecast-db)
endif()

if(POSECAST_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB POSECAST_CORE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/core_*.cc)
  add_executable(core_bench ${POSECAST_CORE_BENCH_SOURCES})
  target_link_libraries(core_bench PRIVATE posecast::core benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(core_bench PRIVATE POSECAST_SHARED_DATA="${POSECAST_SHARED_DATA}")
endif()

file(GLOB POSECAST_SYNTH_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/synth/*_test.cc)
if(POSECAST_SYNTH_TEST_SOURCES AND TARGET posecast_synth)
  posecast_add_test(synth_test
    SOURCES ${POSECAST_SYNTH_TEST_SOURCES} core/test_util.cc core/alloc_counter_test.cc
    LIBS posecast::synth ZLIB::ZLIB
    LABELS synth)
  target_include_directories(synth_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()

file(GLOB POSECAST_SYNTH_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/synth_*.cc)
if(POSECAST_BUILD_BENCHMARKS AND POSECAST_SYNTH_BENCH_SOURCES AND TARGET posecast_synth)
  add_executable(synth_bench ${POSECAST_SYNTH_BENCH_SOURCES})
  target_link_libraries(synth_bench PRIVATE posecast::synth benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(synth_bench PRIVATE POSECAST_SHARED_DATA="${POSECAST_SHARED_DATA}")
endif()

# Service integration tests: the real posecast-server process on loopback.
if(TARGET posecast-server)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(POSECAST_TEST_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
  posecast_add_test(server_test
    SOURCES server/server_integration_test.cc server/actor_metrics_test.cc
            server/token_reload_test.cc server/server_test_util.cc
    LIBS posecast::core posecast::proto PkgConfig::POSECAST_TEST_HTTPLIB
    LABELS server)
  target_include_directories(server_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(server_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>")
  add_dependencies(server_test posecast-server)
  posecast_add_test(server_calibration_test
    SOURCES server/calibration_integration_test.cc server/calibration_state_test.cc
            server/calibrate_tool_test.cc server/actor_lifecycle_test.cc
            server/engine_delete_test.cc server/server_test_util.cc
    LIBS posecast::service posecast::client posecast::proto PkgConfig::POSECAST_TEST_HTTPLIB
    LABELS server)
  target_include_directories(server_calibration_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(server_calibration_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
      POSECAST_CALIBRATE_BIN="$<TARGET_FILE:posecast-calibrate>"
      POSECAST_ACTORS_BIN="$<TARGET_FILE:posecast-actors>")
  add_dependencies(server_calibration_test posecast-server posecast-calibrate posecast-actors)
  posecast_add_test(server_calibration_tokens_test
    SOURCES server/calibration_tokens_test.cc server/server_test_util.cc
    LIBS posecast::synth posecast::proto PkgConfig::POSECAST_TEST_HTTPLIB
    LABELS server)
  target_include_directories(server_calibration_tokens_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(server_calibration_tokens_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>")
  add_dependencies(server_calibration_tokens_test posecast-server)
  if(TARGET posecast_client)
    posecast_add_test(c_api_calibration_test
      SOURCES client/c_api_calibration_test.cc client/c_api_calibration_check.c
              server/server_test_util.cc
      LIBS posecast::synth posecast::client posecast::proto PkgConfig::POSECAST_TEST_HTTPLIB
      LABELS client)
    target_include_directories(c_api_calibration_test PRIVATE ${PROJECT_SOURCE_DIR})
    target_compile_definitions(c_api_calibration_test PRIVATE
        POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>")
    add_dependencies(c_api_calibration_test posecast-server)
  endif()
  posecast_add_test(server_wire_test
    SOURCES server/pose_wire_test.cc LIBS posecast::service posecast::proto LABELS server)
  posecast_add_test(server_unit_test
    SOURCES server/actor_queue_test.cc server/tokens_test.cc server/takes_test.cc
            server/server_test_util.cc
            server/authorizer_test.cc server/wire_convert_test.cc server/service_test.cc
            server/service_fixture.cc
    LIBS posecast::service nlohmann_json::nlohmann_json PkgConfig::POSECAST_TEST_HTTPLIB
    LABELS server)
  target_include_directories(server_unit_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(server_unit_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>")
endif()

# Client SDK: unit tests (no server) and integration tests against the real posecast-server.
if(TARGET posecast_client)
  posecast_add_test(client_test
    SOURCES client/backoff_test.cc client/latency_stats_test.cc client/proto_convert_test.cc
            client/c_api_test.cc client/c_api_check.c client/tools_test.cc
            client/wire_fields_test.cc common/wire_fields.cc
    LIBS posecast::client posecast_client_tools posecast::proto
    LABELS client)
  target_include_directories(client_test PRIVATE ${PROJECT_SOURCE_DIR}/client_sdk/src
                                                 ${PROJECT_SOURCE_DIR})
  if(TARGET posecast-server)
    find_package(nlohmann_json 3 REQUIRED)
    posecast_add_test(client_integration_test
      SOURCES client/client_integration_test.cc client/takes_test.cc client/c_api_takes_check.c
              client/client_test_util.cc
      LIBS posecast::client posecast::proto nlohmann_json::nlohmann_json
      LABELS client)
    target_compile_definitions(client_integration_test PRIVATE
        POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
        POSECAST_SUB_BIN="$<TARGET_FILE:posecast-sub>"
        POSECAST_BENCH_BIN="$<TARGET_FILE:posecast-bench>"
        POSECAST_TAKES_BIN="$<TARGET_FILE:posecast-takes>")
    target_include_directories(client_integration_test PRIVATE ${PROJECT_SOURCE_DIR})
    add_dependencies(client_integration_test posecast-server posecast-sub posecast-bench
                     posecast-takes)
  endif()
endif()

# Sensor agent tests: tests/agent/is900 (protocol library) and tests/agent (agent, uplink, CLI).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/agent/is900/CMakeLists.txt AND TARGET posecast_is900)
  add_subdirectory(agent/is900)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/agent/CMakeLists.txt AND TARGET posecast-agent)
  add_subdirectory(agent)
endif()

# Operations: deploy/ monitoring config against real posecast-server, posecast-bench, Prometheus.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/ops/CMakeLists.txt AND TARGET posecast-server
   AND TARGET posecast-bench)
  add_subdirectory(ops)
endif()

# The cluster on NATS (docs/scale-out.md): servers, edges, nats-server and agents as processes.
add_subdirectory(cluster)
# posecast-web: the gateway's unit tests and the browser tests (tests/web/CMakeLists.txt).
add_subdirectory(web)

# The performance harness's own logic (tools/perf: repeated-run report, stall probe), run with
# Debian's python3 and python3-matplotlib (scripts/setup.sh), as scripts/perf.sh runs it.
add_test(NAME PerfToolsTest COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/perf/perf_tools_test.py -v)
set_tests_properties(PerfToolsTest PROPERTIES LABELS tools)

# The component rules' checker (scripts/check_layering.py), on small trees of its own.
add_test(NAME LayeringCheckTest
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_layering_test.py -v)
set_tests_properties(LayeringCheckTest PROPERTIES LABELS tools)
add_subdirectory(interop)
add_subdirectory(python)
add_subdirectory(bridge)
add_subdirectory(vmc)
