find_package(Ceres REQUIRED)
find_path(FLANN_INCLUDE_DIR flann/flann.hpp REQUIRED)
find_library(LZ4_LIBRARY lz4 REQUIRED)

file(GLOB POSECAST_SYNTH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(posecast_synth ${POSECAST_SYNTH_SOURCES})
add_library(posecast::synth ALIAS posecast_synth)
target_include_directories(posecast_synth PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(posecast_synth SYSTEM PRIVATE ${FLANN_INCLUDE_DIR})
target_link_libraries(posecast_synth PUBLIC posecast::core Ceres::ceres PRIVATE ${LZ4_LIBRARY})
posecast_target_defaults(posecast_synth)
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(posecast_synth PRIVATE nlohmann_json::nlohmann_json)
