# posecast_agent: the uplink (gRPC), the CLI, and the sources over hidapi and the is900 driver.
# posecast-agent: the thin executable. hidapi is linked into the executable only, so that tests
# can link the library against a fake hidapi instead (tests/agent/fake_hidapi.cc).
find_package(CLI11 2.1 CONFIG REQUIRED)
add_library(posecast_agent
  src/cli.cc
  src/hid_source.cc
  src/is900_source.cc
  src/simulate_is900.cc
  src/uplink.cc)
add_library(posecast::agent ALIAS posecast_agent)
target_link_libraries(posecast_agent
  PUBLIC posecast::agent_core posecast::client posecast::is900
  PRIVATE posecast::proto nlohmann_json::nlohmann_json CLI11::CLI11)
posecast_target_defaults(posecast_agent)

find_package(PkgConfig REQUIRED)
pkg_check_modules(POSECAST_HIDAPI REQUIRED IMPORTED_TARGET hidapi-hidraw)

add_executable(posecast-agent src/main.cc)
target_link_libraries(posecast-agent PRIVATE posecast::agent PkgConfig::POSECAST_HIDAPI)
posecast_target_defaults(posecast-agent)
