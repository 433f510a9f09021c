# Third-party interop (DESIGN.md §5 "interop"): posecast's output read by tools we did not write.
# Blender (Debian's blender, headless) imports posecast's BVH files; scripts/setup.sh installs it.
find_program(POSECAST_BLENDER blender)
if(NOT POSECAST_BLENDER)
  # The test then fails saying so (it is not skipped: CI must run it).
  set(POSECAST_BLENDER /usr/bin/blender)
endif()

if(TARGET posecast-db AND TARGET posecast-server AND TARGET posecast_client)
  find_package(nlohmann_json 3 REQUIRED)
  posecast_add_test(interop_bvh_test
    SOURCES blender_import_test.cc bvh_compat_test.cc ../client/client_test_util.cc
    LIBS posecast::client posecast::proto nlohmann_json::nlohmann_json
    LABELS interop)
  target_include_directories(interop_bvh_test PRIVATE ${PROJECT_SOURCE_DIR}
                             ${PROJECT_SOURCE_DIR}/tests/client)
  target_compile_definitions(interop_bvh_test PRIVATE
      POSECAST_DB_BIN="$<TARGET_FILE:posecast-db>"
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
      POSECAST_BLENDER="${POSECAST_BLENDER}"
      POSECAST_BLENDER_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/blender_joints.py")
  add_dependencies(interop_bvh_test posecast-db posecast-server)
endif()

# Node clients on @grpc/grpc-js + @grpc/proto-loader (tests/interop/node, installed there by
# scripts/setup.sh with `npm ci` from the committed package-lock.json).
find_program(POSECAST_NODE node)
if(NOT POSECAST_NODE)
  set(POSECAST_NODE /usr/bin/node)
endif()
if(TARGET posecast-server AND TARGET posecast_client)
  posecast_add_test(interop_node_test
    SOURCES node_client_test.cc ../client/client_test_util.cc
    LIBS posecast::client posecast::proto nlohmann_json::nlohmann_json
    LABELS interop)
  target_include_directories(interop_node_test PRIVATE ${PROJECT_SOURCE_DIR}
                             ${PROJECT_SOURCE_DIR}/tests/client)
  target_compile_definitions(interop_node_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
      POSECAST_NODE="${POSECAST_NODE}"
      POSECAST_NODE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/node"
      POSECAST_PROTO_DIR="${PROJECT_SOURCE_DIR}/proto")
  add_dependencies(interop_node_test posecast-server)
endif()

# posecast-agent vmc fed by a VMC sender on the npm osc package, against posecast-agent replay.
if(TARGET posecast-server AND TARGET posecast-agent AND TARGET posecast_client)
  posecast_add_test(interop_vmc_input_test
    SOURCES vmc_input_test.cc ../client/client_test_util.cc
    LIBS posecast::client posecast::proto nlohmann_json::nlohmann_json
    LABELS interop)
  target_include_directories(interop_vmc_input_test PRIVATE ${PROJECT_SOURCE_DIR}
                             ${PROJECT_SOURCE_DIR}/tests/client)
  target_compile_definitions(interop_vmc_input_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
      POSECAST_AGENT_BIN="$<TARGET_FILE:posecast-agent>"
      POSECAST_NODE="${POSECAST_NODE}"
      POSECAST_NODE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/node")
  add_dependencies(interop_vmc_input_test posecast-server posecast-agent)
endif()
