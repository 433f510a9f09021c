# Operations tests: deploy/ (Prometheus config and alert rules, Grafana dashboard) checked with
# promtool and against a real Prometheus scraping a real posecast-server under posecast-bench load.
# Prometheus and promtool come from the Debian package prometheus (scripts/setup.sh); the tests
# skip with a message when they are absent.
find_package(PkgConfig REQUIRED)
pkg_check_modules(POSECAST_OPS_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json 3 REQUIRED)
find_program(POSECAST_PROMETHEUS_BIN prometheus PATHS /usr/bin NO_CACHE)
find_program(POSECAST_PROMTOOL_BIN promtool PATHS /usr/bin NO_CACHE)
if(NOT POSECAST_PROMETHEUS_BIN)
  set(POSECAST_PROMETHEUS_BIN /usr/bin/prometheus)
endif()
if(NOT POSECAST_PROMTOOL_BIN)
  set(POSECAST_PROMTOOL_BIN /usr/bin/promtool)
endif()

posecast_add_test(ops_test
  SOURCES ops_test.cc ops_test_util.cc ${PROJECT_SOURCE_DIR}/tests/server/server_test_util.cc
  LIBS posecast::core posecast::proto PkgConfig::POSECAST_OPS_HTTPLIB nlohmann_json::nlohmann_json
  LABELS ops)
target_include_directories(ops_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(ops_test PRIVATE
    POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
    POSECAST_BENCH_BIN="$<TARGET_FILE:posecast-bench>"
    POSECAST_DEPLOY_DIR="${PROJECT_SOURCE_DIR}/deploy"
    POSECAST_PROMETHEUS_BIN="${POSECAST_PROMETHEUS_BIN}"
    POSECAST_PROMTOOL_BIN="${POSECAST_PROMTOOL_BIN}")
add_dependencies(ops_test posecast-server posecast-bench)
