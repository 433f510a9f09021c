# posecast_service: actor registry, ingest, synthesis workers, fan-out, auth, health, metrics.
find_package(spdlog CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 2.1 CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(POSECAST_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# The cluster's NATS client (libnats-dev; docs/scale-out.md).
pkg_check_modules(POSECAST_NATS REQUIRED IMPORTED_TARGET libnats)

include(${CMAKE_CURRENT_SOURCE_DIR}/tokens.cmake)
add_library(posecast_service
  src/actor.cc
  src/actor_handler.cc
  src/authorizer.cc
  src/calibration_handler.cc
  src/calibration_sessions.cc
  src/calibration_store.cc
  src/cluster.cc
  src/engine.cc
  src/frame_validation.cc
  src/metrics.cc
  src/nats_link.cc
  src/options.cc
  src/pose_wire.cc
  src/process_setup.cc
  src/server.cc
  src/service.cc
  src/stats_handler.cc
  src/stream_handler.cc
  src/subscribe_reactor.cc
  src/take_handler.cc
  src/takes.cc
  src/wire_convert.cc)
add_library(posecast::service ALIAS posecast_service)
target_include_directories(posecast_service PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(posecast_service
  PUBLIC posecast::synth posecast::proto posecast_tokens spdlog::spdlog
  PRIVATE posecast_grpcxx_reflection PkgConfig::POSECAST_HTTPLIB nlohmann_json::nlohmann_json
          CLI11::CLI11 PkgConfig::POSECAST_NATS)
posecast_target_defaults(posecast_service)

# posecast_edge: the fan-out edge (posecast-server --role edge): the read side of posecast.v1
# for every actor of a cluster, from NATS.
add_library(posecast_edge src/edge.cc)
add_library(posecast::edge ALIAS posecast_edge)
target_link_libraries(posecast_edge
  PUBLIC posecast::service
  PRIVATE posecast_grpcxx_reflection PkgConfig::POSECAST_HTTPLIB)
posecast_target_defaults(posecast_edge)

add_executable(posecast-server main.cc)
target_link_libraries(posecast-server PRIVATE posecast::service posecast::edge)
posecast_target_defaults(posecast-server)
install(TARGETS posecast-server RUNTIME DESTINATION bin)

# The embedded default database's skeleton model (server/data/README.md), compiled in.
set(POSECAST_DEFAULT_SKM_FILE ${CMAKE_CURRENT_SOURCE_DIR}/data/cmu_skeleton_model.skm)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${POSECAST_DEFAULT_SKM_FILE})
file(READ ${POSECAST_DEFAULT_SKM_FILE} POSECAST_DEFAULT_SKM)
configure_file(src/default_skeleton_model.cc.in
               ${CMAKE_CURRENT_BINARY_DIR}/default_skeleton_model.cc @ONLY)
target_sources(posecast_service PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/default_skeleton_model.cc)
target_include_directories(posecast_service PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
