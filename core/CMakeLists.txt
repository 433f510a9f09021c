# posecast_core: skeletons, poses, forward kinematics, rotations, the sensor model and sensor
# frames, the ASF/AMC/BVH readers and writers, the .pcdb motion database and .pcrec recording
# formats, resampling and timelines, the procedural default motions. Eigen and abseil only.
add_library(posecast_core
  src/amc.cc
  src/asf.cc
  src/bvh.cc
  src/compare.cc
  src/database_format.cc
  src/file_io.cc
  src/forward_kinematics.cc
  src/frame_assembler.cc
  src/mirror.cc
  src/motion_database.cc
  src/motion_input.cc
  src/procedural.cc
  src/recording.cc
  src/resample.cc
  src/rotation.cc
  src/sensor_model.cc
  src/sensor_signals.cc
  src/skeleton.cc
  src/station_map.cc
  src/text_scanner.cc
  src/timeline.cc
  src/tracked_frame.cc)
add_library(posecast::core ALIAS posecast_core)
target_include_directories(posecast_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posecast_core
  PUBLIC Eigen3::Eigen absl::status absl::statusor absl::strings absl::str_format
  PRIVATE ZLIB::ZLIB)
posecast_target_defaults(posecast_core)
posecast_cpu_check(posecast_core)
