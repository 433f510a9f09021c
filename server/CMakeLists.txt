# posecast_service: actor registry, ingest, synthesis workers, fan-out, auth, health, metrics.
find_package(spdlog CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(POSECAST_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

include(${CMAKE_CURRENT_SOURCE_DIR}/tokens.cmake)
add_library(posecast_service
  src/actor.cc
  src/actor_handler.cc
  src/authorizer.cc
  src/calibration_handler.cc
  src/calibration_sessions.cc
  src/calibration_store.cc
  src/engine.cc
  src/frame_validation.cc
  src/metrics.cc
  src/options.cc
  src/pose_wire.cc
  src/server.cc
  src/service.cc
  src/stats_handler.cc
  src/stream_handler.cc
  src/take_handler.cc
  src/takes.cc
  src/wire_convert.cc)
add_library(posecast::service ALIAS posecast_service)
target_include_directories(posecast_service PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(posecast_service
  PUBLIC posecast::synth posecast::proto posecast_tokens spdlog::spdlog
  PRIVATE posecast_grpcxx_reflection PkgConfig::POSECAST_HTTPLIB nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast_service)

add_executable(posecast-server main.cc)
target_link_libraries(posecast-server PRIVATE posecast::service)
posecast_target_defaults(posecast-server)
install(TARGETS posecast-server RUNTIME DESTINATION bin)
