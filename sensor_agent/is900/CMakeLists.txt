# posecast_is900: the IS-900 protocol (decoder, encoder, status record, setup/device driver,
# links, clock mapping, emulator + pty simulator) and the decoding of raw IS-900 recordings.
# Depends on core, Eigen, abseil and Threads only — no gRPC — so that posecast-db and the fuzz
# build have it too.
add_library(posecast_is900
  src/clock.cc
  src/decoder.cc
  src/device.cc
  src/emulator.cc
  src/encoder.cc
  src/frame_transform.cc
  src/link.cc
  src/protocol.cc
  src/recording_decoder.cc
  src/simulator.cc
  src/status_record.cc)
add_library(posecast::is900 ALIAS posecast_is900)
target_include_directories(posecast_is900 PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posecast_is900
  PUBLIC posecast::core Eigen3::Eigen absl::status absl::statusor absl::strings
         absl::str_format absl::function_ref absl::time Threads::Threads)
posecast_target_defaults(posecast_is900)
