file(GLOB POSECAST_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(posecast_core ${POSECAST_CORE_SOURCES})
add_library(posecast::core ALIAS posecast_core)
target_include_directories(posecast_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posecast_core
  PUBLIC Eigen3::Eigen absl::status absl::statusor absl::strings absl::str_format
  PRIVATE ZLIB::ZLIB)
posecast_target_defaults(posecast_core)
posecast_cpu_check(posecast_core)
