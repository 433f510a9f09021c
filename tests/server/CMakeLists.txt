# server_test: the service's in-process tests (posecast::service without a server process: the
# input queue, tokens, takes, the pose wire encoding, the engine). The tests that run the real
# posecast-server are in e2e_test (tests/CMakeLists.txt).
#
# posecast_server_test_util: what both kinds share (server_test_util.h) — the generated stubs
# made easy (Prepare, Publisher, Subscriber, health), simulated sensor frames as the proto, HTTP
# and Prometheus text. The process wrapper (server_process.h) is e2e_test's alone.
add_library(posecast_server_test_util STATIC server_test_util.cc)
posecast_target_defaults(posecast_server_test_util)
target_link_libraries(posecast_server_test_util PUBLIC
    posecast_test_common posecast::core posecast::proto PkgConfig::POSECAST_TEST_HTTPLIB GTest::gtest)

posecast_add_test(server_test
  SOURCES actor_queue_test.cc engine_delete_test.cc pose_wire_test.cc takes_test.cc
          tokens_test.cc
  LIBS posecast::service posecast_server_test_util nlohmann_json::nlohmann_json
  LABELS server)
