# client_test: the client SDK without a server — reconnect backoff, latency statistics, proto
# conversions, the C API's argument checks (from C: c_api_check.c), the tools' flags, recorder
# and stick figure, and whether the SDK converts every field of posecast.v1 (wire_fields_test.cc,
# on tests/common's harness). The SDK against a real posecast-server is in e2e_test (tests/CMakeLists.txt).
posecast_add_test(client_test
  SOURCES backoff_test.cc c_api_check.c c_api_test.cc latency_stats_test.cc
          proto_convert_test.cc tools_test.cc wire_fields_test.cc
  LIBS posecast::client posecast_client_tools posecast::proto posecast_test_wire
  LABELS client)
target_include_directories(client_test PRIVATE ${PROJECT_SOURCE_DIR}/client_sdk/src)
