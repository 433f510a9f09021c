# server_test: the service's in-process tests (posecast::service without a server process: the
# input queue, tokens, takes, the pose wire encoding, the engine, the authoriser, the wire
# conversions, the real service and engine behind gRPC in the test process — InProcessServer,
# service_fixture.h: RPC behaviour such as who may calibrate (calibration_tokens_test.cc) — and
# the cluster's pieces: framing, names, option refusals). The tests that
# run the real posecast-server are in e2e_test (tests/CMakeLists.txt), the cluster's in
# tests/cluster.
#
# posecast_server_test_util: what both kinds share (server_test_util.h) — the generated stubs
# made easy (Prepare, Publisher, Subscriber, health), simulated sensor frames as the proto, HTTP
# and Prometheus text. The process wrapper (server_process.h) is e2e_test's alone.
add_library(posecast_server_test_util STATIC server_test_util.cc)
posecast_target_defaults(posecast_server_test_util)
target_link_libraries(posecast_server_test_util PUBLIC
    posecast_test_common posecast::core posecast::proto PkgConfig::POSECAST_TEST_HTTPLIB GTest::gtest)

posecast_add_test(server_test
  SOURCES actor_queue_test.cc authorizer_test.cc calibration_tokens_test.cc cluster_unit_test.cc
          engine_delete_test.cc pose_wire_test.cc service_fixture.cc service_rpc_test.cc
          service_test.cc takes_test.cc tokens_test.cc wire_convert_test.cc
  LIBS posecast::service posecast_server_test_util posecast_test_wire
       nlohmann_json::nlohmann_json
  NO_DISCOVERY)
# The cluster's suites carry `cluster` too (ctest -L cluster: docs/scale-out.md).
posecast_discover_suites(server_test LABELS server cluster SUITES
    ClusterPoseTest ClusterNamesTest ClusterOptionsTest NatsOptionsTest NatsLinkTest)
posecast_discover_suites(server_test LABELS server OTHERS)
