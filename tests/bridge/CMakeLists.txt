# posecast-bridge: bridge_test, posecast_bridge in-process (the OSC 1.0 layout and the humanoid
# rig), and bridge_e2e_test, the tool against the real posecast-server with decoders we did not
# write: the npm `osc` package under node (VMC) and liblo's oscdump (VRChat), both installed by
# scripts/setup.sh (a real-process suite of its own for those programs: tests/CMakeLists.txt).
if(TARGET posecast_bridge)
  posecast_add_test(bridge_test
    SOURCES osc_test.cc humanoid_test.cc
    LIBS posecast::bridge
    LABELS bridge)
endif()

find_program(POSECAST_OSCDUMP oscdump)
if(NOT POSECAST_OSCDUMP)
  set(POSECAST_OSCDUMP /usr/bin/oscdump)  # the test then fails saying so
endif()
find_program(POSECAST_NODE node)
if(NOT POSECAST_NODE)
  set(POSECAST_NODE /usr/bin/node)
endif()
if(TARGET posecast-bridge AND TARGET posecast-server)
  find_package(nlohmann_json 3 REQUIRED)
  posecast_add_test(bridge_e2e_test
    SOURCES bridge_e2e_test.cc ${PROJECT_SOURCE_DIR}/tests/client/client_test_util.cc
    LIBS posecast::bridge posecast::proto posecast_test_common nlohmann_json::nlohmann_json
    LABELS bridge e2e)
  target_include_directories(bridge_e2e_test PRIVATE ${PROJECT_SOURCE_DIR}
                             ${PROJECT_SOURCE_DIR}/tests/client)
  target_compile_definitions(bridge_e2e_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
      POSECAST_BRIDGE_BIN="$<TARGET_FILE:posecast-bridge>"
      POSECAST_OSCDUMP="${POSECAST_OSCDUMP}"
      POSECAST_NODE="${POSECAST_NODE}"
      POSECAST_NODE_DIR="${PROJECT_SOURCE_DIR}/tests/interop/node")
  add_dependencies(bridge_e2e_test posecast-server posecast-bridge)
endif()

if(POSECAST_BUILD_BENCHMARKS AND TARGET posecast_bridge)
  find_package(benchmark REQUIRED)
  add_executable(bridge_bench bridge_bench.cc)
  target_link_libraries(bridge_bench PRIVATE posecast::bridge benchmark::benchmark)
  posecast_target_defaults(bridge_bench)
endif()
