# posecast_is900: the IS-900 protocol (decoder, encoder, status record, setup/device driver,
# links, clock mapping, emulator + pty simulator). Depends on core, Eigen, abseil and Threads
# only — no gRPC — so the fuzz build has it too.
file(GLOB POSECAST_IS900_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(posecast_is900 ${POSECAST_IS900_SOURCES})
add_library(posecast::is900 ALIAS posecast_is900)
target_include_directories(posecast_is900 PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posecast_is900
  PUBLIC posecast::core Eigen3::Eigen absl::status absl::statusor absl::strings
         absl::str_format absl::function_ref absl::time Threads::Threads)
posecast_target_defaults(posecast_is900)
