# cluster_e2e_test: the cluster's real-process tests (docs/scale-out.md): nats-server (Debian's,
# JetStream in a temporary store on loopback), posecast servers and edges, sensor agents — a
# real-process suite of its own for nats-server (tests/CMakeLists.txt). The cluster's pieces
# without processes (framing, names, option refusals) are in server_test, labelled `cluster` too.
find_program(POSECAST_NATS_SERVER_EXE nats-server PATHS /usr/bin /usr/sbin)
if(NOT POSECAST_NATS_SERVER_EXE)
  message(WARNING "nats-server not found (scripts/setup.sh installs it): no cluster tests")
elseif(TARGET posecast-server AND TARGET posecast-agent AND TARGET posecast-bridge
       AND TARGET posecast-web)
  find_program(POSECAST_CLUSTER_NODE node)
  if(NOT POSECAST_CLUSTER_NODE)
    set(POSECAST_CLUSTER_NODE /usr/bin/node)  # the test then fails saying so
  endif()
  posecast_add_test(cluster_e2e_test
    SOURCES cluster_test.cc cluster_test_util.cc
    LIBS posecast_server_test_util posecast::synth posecast::proto nlohmann_json::nlohmann_json
    LABELS cluster e2e)
  target_compile_definitions(cluster_e2e_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
      POSECAST_AGENT_BIN="$<TARGET_FILE:posecast-agent>"
      POSECAST_NATS_SERVER_BIN="${POSECAST_NATS_SERVER_EXE}"
      # A Node subscriber on an edge (tests/interop/node, installed by scripts/setup.sh).
      POSECAST_NODE="${POSECAST_CLUSTER_NODE}"
      POSECAST_NODE_DIR="${PROJECT_SOURCE_DIR}/tests/interop/node"
      POSECAST_PROTO_DIR="${PROJECT_SOURCE_DIR}/proto"
      POSECAST_BRIDGE_BIN="$<TARGET_FILE:posecast-bridge>"
      POSECAST_WEB_BIN="$<TARGET_FILE:posecast-web>")
  add_dependencies(cluster_e2e_test posecast-server posecast-agent posecast-bridge posecast-web)
endif()

# The cluster's load (docs/performance.md, "Cluster"; tools/perf/cluster_perf.py runs it).
if(TARGET posecast_client)
  find_package(nlohmann_json 3 REQUIRED)
  add_executable(cluster_load_for_tests cluster_load_main.cc)
  target_link_libraries(cluster_load_for_tests PRIVATE posecast::client posecast::core
                        nlohmann_json::nlohmann_json)
  posecast_target_defaults(cluster_load_for_tests)
endif()
