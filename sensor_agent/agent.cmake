# posecast_agent: the uplink (gRPC), the CLI, and the sources over hidapi and the is900 driver.
# posecast-agent: the thin executable. hidapi is linked into the executable only, so that tests
# can link the library against a fake hidapi instead (tests/agent/fake_hidapi.cc).
add_library(posecast_agent
  src/cli.cc
  src/uplink.cc)
add_library(posecast::agent ALIAS posecast_agent)
target_link_libraries(posecast_agent
  PUBLIC posecast::agent_core posecast::client
  PRIVATE posecast::proto)
posecast_target_defaults(posecast_agent)

add_executable(posecast-agent src/main.cc)
target_link_libraries(posecast-agent PRIVATE posecast::agent)
posecast_target_defaults(posecast-agent)
