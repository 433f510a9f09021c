# posecast sensor agent.
#   is900/  posecast_is900: the IS-900 protocol (decoder, encoder, setup, links, pty simulator);
#           depends on core only, so the fuzz build has it too.
#   the rest: sources, station mapping, uplink, posecast-agent (gRPC; not in the fuzz build).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/is900/CMakeLists.txt)
  add_subdirectory(is900)
endif()
if(NOT POSECAST_BUILD_FUZZERS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/agent.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/agent.cmake)
endif()
