# The tests (docs/testing.md, "CTest"). Three rules place every test:
# * A test that runs in one process goes into its library's binary, defined in that library's
#   folder: core_test, synth_test, is900_test (agent/is900), server_test (posecast_service, the
#   cluster's pieces included), client_test, agent_test (posecast_agent and posecast_agent_core),
#   dbtools_test (database_tools), web_test (posecast_web), bridge_test (posecast_bridge).
# * A test that starts processes (posecast-server, posecast-agent, the SDK tools, posecast-db,
#   Prometheus) goes into e2e_test, below.
# * Except a real-process test that needs a third-party program posecast does not build on —
#   nats-server (tests/cluster), node with the npm packages and liblo's oscdump (tests/bridge,
#   tests/interop, tests/web), Blender (tests/interop), headless Chromium (tests/web), Python's
#   grpcio (tests/python): those are their folder's own e2e binary or script test —
#   cluster_e2e_test, bridge_e2e_test, interop_e2e_test, WebBrowserTest, PythonClientTest.
# Every real-process test carries the label `e2e` besides its component's (`-LE e2e` runs what
# needs no process). The shared helpers (child processes, waiting, files, ports, clocks) are
# tests/common's posecast_test_common; the wire-coverage harness is its posecast_test_wire. Test
# binaries and benchmarks go to build/tests/.
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(POSECAST_TEST_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

add_subdirectory(common)
add_subdirectory(core)
if(TARGET posecast_synth)
  add_subdirectory(synth)
endif()
add_subdirectory(agent/is900)
if(TARGET posecast_service)
  add_subdirectory(server)
endif()
if(TARGET posecast_client)
  add_subdirectory(client)
endif()
if(TARGET posecast_agent)
  add_subdirectory(agent)
endif()
if(TARGET posecast-db)
  add_subdirectory(database_tools)
endif()
if(TARGET posecast_web)
  add_subdirectory(web)
endif()
add_subdirectory(bridge)
if(POSECAST_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# e2e_test: the real processes on loopback. Each component's tests keep their label (so
# `ctest -L server` runs the service's tests of both kinds) and all carry `e2e`; the labels are
# given per GoogleTest suite, so a new suite in these files gets a line in the lists below.
if(TARGET posecast-server AND TARGET posecast-agent AND TARGET posecast-db)
  find_program(POSECAST_PROMETHEUS_BIN prometheus PATHS /usr/bin NO_CACHE)
  find_program(POSECAST_PROMTOOL_BIN promtool PATHS /usr/bin NO_CACHE)
  if(NOT POSECAST_PROMETHEUS_BIN)
    set(POSECAST_PROMETHEUS_BIN /usr/bin/prometheus)
  endif()
  if(NOT POSECAST_PROMTOOL_BIN)
    set(POSECAST_PROMTOOL_BIN /usr/bin/promtool)
  endif()
  posecast_add_test(e2e_test
    SOURCES
      # posecast-server: health while loading, ingest counters, TLS, shutdown, flags; metrics;
      # token reload by signal and by watching; calibration sessions and state files;
      # posecast-calibrate and posecast-actors; actor lifecycle.
      server/server_integration_test.cc server/actor_metrics_test.cc server/token_reload_test.cc
      server/calibration_integration_test.cc server/calibration_state_test.cc
      server/calibrate_tool_test.cc server/actor_lifecycle_test.cc server/server_process.cc
      # The client SDK and its tools against the server: streams, reconnects, auth, takes, the C
      # API's calibration and takes calls (from C: c_api_*_check.c).
      client/client_integration_test.cc client/takes_test.cc client/c_api_takes_check.c
      client/c_api_calibration_test.cc client/c_api_calibration_check.c client/client_test_util.cc
      # posecast-agent: CLI, uplink, tokens, server restarts; simulate-is900 → is900 → server →
      # posecast-sub; take recordings replayed; repair.
      agent/agent_uplink_test.cc agent/agent_e2e_test.cc agent/agent_test_util.cc
      # deploy/: promtool on the Prometheus files, and a real Prometheus scraping the server.
      ops/ops_test.cc ops/ops_test_util.cc
      # The posecast-db executable: main() forwarding to the library, the start-up CPU check.
      database_tools/posecast_db_process_test.cc
    LIBS posecast_server_test_util posecast_test_common posecast::client posecast::dbtools
         posecast::synth
         posecast::proto posecast::core PkgConfig::POSECAST_TEST_HTTPLIB
         nlohmann_json::nlohmann_json
    NO_DISCOVERY)
  target_compile_definitions(e2e_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
      POSECAST_CALIBRATE_BIN="$<TARGET_FILE:posecast-calibrate>"
      POSECAST_ACTORS_BIN="$<TARGET_FILE:posecast-actors>"
      POSECAST_SUB_BIN="$<TARGET_FILE:posecast-sub>"
      POSECAST_BENCH_BIN="$<TARGET_FILE:posecast-bench>"
      POSECAST_TAKES_BIN="$<TARGET_FILE:posecast-takes>"
      POSECAST_AGENT_BIN="$<TARGET_FILE:posecast-agent>"
      POSECAST_DB_BIN="$<TARGET_FILE:posecast-db>"
      POSECAST_DB_TOOL="$<TARGET_FILE:posecast-db>"
      POSECAST_CPU_LEVEL="${POSECAST_CPU_LEVEL}"
      POSECAST_DEPLOY_DIR="${PROJECT_SOURCE_DIR}/deploy"
      POSECAST_PROMETHEUS_BIN="${POSECAST_PROMETHEUS_BIN}"
      POSECAST_PROMTOOL_BIN="${POSECAST_PROMTOOL_BIN}")
  add_dependencies(e2e_test posecast-server posecast-calibrate posecast-actors posecast-sub
                   posecast-bench posecast-takes posecast-agent posecast-db)
  posecast_discover_suites(e2e_test LABELS server e2e SUITES
      ServerTest TlsServerTest ShutdownTest MirrorDbServerTest ServerFlags
      ActorMetricsTest TokenReloadTest CalibrationServerTest CalibrationStateTest
      CalibrateToolTest ActorLifecycleTest)
  posecast_discover_suites(e2e_test LABELS client e2e SUITES
      ClientIntegrationTest ClientReconnectTest ClientAuthTest TakesTest CApiCalibrationTest)
  posecast_discover_suites(e2e_test LABELS agent e2e SUITES
      AgentCliTest AgentServerTest AgentAuthTest AgentE2eTest AgentTakeReplayTest AgentRepairTest
      AgentCliHelpTest)
  posecast_discover_suites(e2e_test LABELS ops e2e SUITES OpsDeployTest OpsStackTest)
  posecast_discover_suites(e2e_test LABELS tools e2e SUITES PosecastDbProcessTest)
  posecast_discover_suites(e2e_test LABELS e2e OTHERS)
endif()

# The real-process suites that need third-party programs (the rule above), each in its folder.
add_subdirectory(cluster)
add_subdirectory(interop)
add_subdirectory(python)

# The performance harness's own logic (tools/perf: repeated-run report, stall probe), run with
# Debian's python3 and python3-matplotlib (scripts/setup.sh), as scripts/perf.sh runs it.
add_test(NAME PerfToolsTest COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/perf/perf_tools_test.py -v)
set_tests_properties(PerfToolsTest PROPERTIES LABELS tools)

# The component rules' checker (scripts/check_layering.py), on small trees of its own.
add_test(NAME LayeringCheckTest
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_layering_test.py -v)
set_tests_properties(LayeringCheckTest PROPERTIES LABELS tools)
