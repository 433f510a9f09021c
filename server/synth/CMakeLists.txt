# The calibration recording format needs only core: its own library, so that the fuzz build has
# the parser without compiling the solver, Ceres and FLANN under the sanitizers.
add_library(posecast_calibration_recording src/calibration_recording.cc)
target_include_directories(posecast_calibration_recording PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(posecast_calibration_recording PUBLIC posecast::core)
posecast_target_defaults(posecast_calibration_recording)
if(POSECAST_BUILD_FUZZERS)
  return()
endif()

find_package(Ceres REQUIRED)
find_path(FLANN_INCLUDE_DIR flann/flann.hpp REQUIRED)
find_library(LZ4_LIBRARY lz4 REQUIRED)

file(GLOB POSECAST_SYNTH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
list(REMOVE_ITEM POSECAST_SYNTH_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/calibration_recording.cc)
add_library(posecast_synth ${POSECAST_SYNTH_SOURCES})
add_library(posecast::synth ALIAS posecast_synth)
target_include_directories(posecast_synth PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(posecast_synth SYSTEM PRIVATE ${FLANN_INCLUDE_DIR})
target_link_libraries(posecast_synth PUBLIC posecast::core posecast_calibration_recording Ceres::ceres
  PRIVATE ${LZ4_LIBRARY})
posecast_target_defaults(posecast_synth)
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(posecast_synth PRIVATE nlohmann_json::nlohmann_json)
