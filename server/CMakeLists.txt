add_subdirectory(synth)

# posecast_service: actor registry, ingest, synthesis workers, fan-out, auth, health, metrics.
find_package(spdlog CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(POSECAST_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

include(${CMAKE_CURRENT_SOURCE_DIR}/tokens.cmake)
file(GLOB POSECAST_SERVICE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
list(REMOVE_ITEM POSECAST_SERVICE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/tokens.cc)
add_library(posecast_service ${POSECAST_SERVICE_SOURCES})
add_library(posecast::service ALIAS posecast_service)
target_include_directories(posecast_service PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(posecast_service
  PUBLIC posecast::synth posecast::proto posecast_tokens spdlog::spdlog
  PRIVATE posecast::agent_core posecast_grpcxx_reflection PkgConfig::POSECAST_HTTPLIB nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast_service)

add_executable(posecast-server main.cc)
target_link_libraries(posecast-server PRIVATE posecast::service)
posecast_target_defaults(posecast-server)
install(TARGETS posecast-server RUNTIME DESTINATION bin)
