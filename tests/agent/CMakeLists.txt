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
