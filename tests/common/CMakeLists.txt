# posecast_test_common: the helpers every test binary that runs programs or touches files shares
# (docs/testing.md) — child processes with captured output, signals and bounded waits
# (process.h), polling and port files (wait.h), temporary folders and whole files (files.h),
# loopback ports (net.h) and the wall clock (clock.h). No gRPC: in-process tests of any library
# may link it.
add_library(posecast_test_common STATIC files.cc net.cc process.cc wait.cc)
posecast_target_defaults(posecast_test_common)
target_include_directories(posecast_test_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(posecast_test_common PUBLIC absl::status absl::statusor GTest::gtest)

# common_test: the helpers themselves, on /bin/sh children (exit codes, signals, timeouts, logs,
# port files); labelled with the other tests of the project's own tooling.
posecast_add_test(common_test SOURCES common_test.cc LIBS posecast_test_common LABELS tools)

# posecast_test_wire: the wire-coverage harness (wire_fields.h) — does a side of the wire convert
# every field of posecast.v1? — for client_test and server_test. It needs Protobuf, so it is
# apart from posecast_test_common.
if(TARGET posecast_proto)
  add_library(posecast_test_wire STATIC wire_fields.cc)
  posecast_target_defaults(posecast_test_wire)
  target_include_directories(posecast_test_wire PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(posecast_test_wire PUBLIC posecast::proto absl::status absl::statusor
                        absl::strings)
endif()
