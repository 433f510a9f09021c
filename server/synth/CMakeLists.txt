# The synthesis engine's file formats (calibration recordings, skeleton models) need only core,
# Eigen and JSON: their own library, so that the fuzz build has the parsers without compiling the
# solver, Ceres and FLANN under the sanitizers.
find_package(nlohmann_json 3 REQUIRED)
add_library(posecast_synth_formats src/calibration_recording.cc src/calibration_file.cc
  src/skeleton_model.cc)
target_include_directories(posecast_synth_formats PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(posecast_synth_formats PUBLIC posecast::core
  PRIVATE nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast_synth_formats)
if(POSECAST_BUILD_FUZZERS)
  return()
endif()

find_package(Ceres REQUIRED)
find_path(FLANN_INCLUDE_DIR flann/flann.hpp REQUIRED)
find_library(LZ4_LIBRARY lz4 REQUIRED)

file(GLOB POSECAST_SYNTH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
list(REMOVE_ITEM POSECAST_SYNTH_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/calibration_recording.cc
     ${CMAKE_CURRENT_SOURCE_DIR}/src/calibration_file.cc ${CMAKE_CURRENT_SOURCE_DIR}/src/skeleton_model.cc)
add_library(posecast_synth ${POSECAST_SYNTH_SOURCES})
add_library(posecast::synth ALIAS posecast_synth)
target_include_directories(posecast_synth PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(posecast_synth SYSTEM PRIVATE ${FLANN_INCLUDE_DIR})
target_link_libraries(posecast_synth PUBLIC posecast::core posecast_synth_formats Ceres::ceres
  PRIVATE ${LZ4_LIBRARY})
posecast_target_defaults(posecast_synth)
target_link_libraries(posecast_synth PRIVATE nlohmann_json::nlohmann_json)
