find_package(nlohmann_json 3 REQUIRED)
# Sensor agent tests. agent_core_test: the gRPC-free library (mapping, boresight, assembly,
# recordings, replay, simulate, buffer, run loop). agent_test: the uplink, the CLI and the
# sources over hidapi (linked against a fake hidapi) and the is900 driver, against real
# posecast-server / posecast-sub / posecast-agent processes.
file(GLOB POSECAST_AGENT_CORE_TEST_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/core_*_test.cc)
posecast_add_test(agent_core_test
  SOURCES ${POSECAST_AGENT_CORE_TEST_SOURCES}
  LIBS posecast::agent_core posecast::core nlohmann_json::nlohmann_json
  LABELS agent)
target_compile_definitions(agent_core_test PRIVATE
    POSECAST_AGENT_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")

# agent_test: the HID source over a link-time fake of hidapi (fake_hidapi.cc stands in for
# libhidapi), and process-level tests of posecast-agent against the real server (tests/client's
# restartable ServerProcess and simulated walk are reused).
if(TARGET posecast-server)
  posecast_add_test(agent_test
    SOURCES agent_uplink_test.cc agent_hid_test.cc agent_is900_test.cc agent_e2e_test.cc
            agent_test_util.cc
            fake_hidapi.cc
            ${PROJECT_SOURCE_DIR}/tests/client/client_test_util.cc
    LIBS posecast::agent posecast::is900 posecast::client posecast::proto
         nlohmann_json::nlohmann_json
    LABELS agent)
  target_include_directories(agent_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/client)
  target_compile_definitions(agent_test PRIVATE
      POSECAST_SERVER_BIN="$<TARGET_FILE:posecast-server>"
      POSECAST_SUB_BIN="$<TARGET_FILE:posecast-sub>"
      POSECAST_AGENT_BIN="$<TARGET_FILE:posecast-agent>"
      POSECAST_DB_BIN="$<TARGET_FILE:posecast-db>")
  add_dependencies(agent_test posecast-server posecast-sub posecast-agent posecast-db)
endif()
