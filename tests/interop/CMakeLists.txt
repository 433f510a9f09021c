# Third-party interop (DESIGN.md §5 "interop"): posecast's output read by tools we did not write.
# Blender (Debian's blender, headless) imports posecast's BVH files; scripts/setup.sh installs it.
find_program(POSECAST_BLENDER blender)
if(NOT POSECAST_BLENDER)
  # The test then fails saying so (it is not skipped: CI must run it).
  set(POSECAST_BLENDER /usr/bin/blender)
endif()

find_program(POSECAST_NODE node)
if(NOT POSECAST_NODE)
  set(POSECAST_NODE /usr/bin/node)
endif()

# interop_e2e_test: Blender imports posecast's BVH files (blender_import_test.cc), older
# posecast-db BVH files still import (bvh_compat_test.cc), and Node clients on @grpc/grpc-js +
# @grpc/proto-loader (tests/interop/node, installed there by scripts/setup.sh with `npm ci` from
# the committed package-lock.json) subscribe to the real posecast-server (node_client_test.cc),
# and posecast-agent vmc fed by a VMC sender on the npm osc package gives the poses of
# posecast-agent replay (vmc_input_test.cc). A real-process suite of its own for those programs
# (tests/CMakeLists.txt).
if(TARGET posecast-db AND TARGET posecast-server AND TARGET posecast-agent
   AND TARGET posecast_client)
  find_package(nlohmann_json 3 REQUIRED)
  posecast_add_test(interop_e2e_test
    SOURCES blender_import_test.cc bvh_compat_test.cc node_client_test.cc vmc_input_test.cc
            ${PROJECT_SOURCE_DIR}/tests/client/client_test_util.cc
    LIBS posecast::client posecast::proto posecast_test_common nlohmann_json::nlohmann_json
    LABELS interop e2e)
  target_include_directories(interop_e2e_test PRIVATE ${PROJECT_SOURCE_DIR}
                             ${PROJECT_SOURCE_DIR}/tests/client)
  target_compile_definitions(interop_e2e_test PRIVATE
      POSECAST_DB_BIN="$<TARGET_FILE:posecast-db>"
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
      POSECAST_AGENT_BIN="$<TARGET_FILE:posecast-agent>"
      POSECAST_BLENDER="${POSECAST_BLENDER}"
      POSECAST_BLENDER_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/blender_joints.py"
      POSECAST_NODE="${POSECAST_NODE}"
      POSECAST_NODE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/node"
      POSECAST_PROTO_DIR="${PROJECT_SOURCE_DIR}/proto")
  add_dependencies(interop_e2e_test posecast-db posecast-server posecast-agent)
endif()
