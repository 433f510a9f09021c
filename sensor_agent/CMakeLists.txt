# posecast sensor agent.
#   is900/  posecast_is900: the IS-900 protocol and raw-recording decoding (added by the top
#           level: posecast-db uses it too).
#   posecast_agent_core: the gRPC-free part of the agent (sources, boresight, HID report
#           decoding, replay, simulate, the run loop); in the fuzz build too
#           (tests/fuzz/hid_report_fuzzer.cc). Frames, station maps, frame assembly and
#           recordings are core's.
#   agent.cmake: the uplink, the sources that need hidapi or the is900 driver, posecast-agent
#           (gRPC; not in the fuzz build).

find_package(nlohmann_json 3 REQUIRED)
add_library(posecast_agent_core
  src/boresight.cc
  src/frame_buffer.cc
  src/hid_report.cc
  src/is900_replay.cc
  src/reopening_source.cc
  src/replay.cc
  src/runner.cc
  src/simulate.cc
  src/vmc_input.cc
  src/vmc_source.cc)
add_library(posecast::agent_core ALIAS posecast_agent_core)
target_include_directories(posecast_agent_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posecast_agent_core
  PUBLIC posecast::core posecast::is900 Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast_agent_core)

if(NOT POSECAST_BUILD_FUZZERS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/agent.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/agent.cmake)
endif()
