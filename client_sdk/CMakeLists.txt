# posecast_client: the subscribe SDK for renderers and game clients (C++ and C API), the
# posecast-sub and posecast-bench tools, and the example program. Installed with a CMake package
# (find_package(posecast_client) → posecast::client) and a pkg-config file (posecast_client.pc).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
find_package(PkgConfig REQUIRED)
pkg_check_modules(POSECAST_CAIRO REQUIRED IMPORTED_TARGET cairo)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 2.1 CONFIG REQUIRED)

add_library(posecast_client
    src/backoff.cc
    src/client.cc
    src/client_types.cc
    src/latency_stats.cc
    src/posecast_c.cc
    src/proto_convert.cc)
add_library(posecast::client ALIAS posecast_client)
set_target_properties(posecast_client PROPERTIES EXPORT_NAME client)
target_include_directories(posecast_client
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posecast_client
    PUBLIC posecast::core Threads::Threads
    PRIVATE posecast::proto)
posecast_target_defaults(posecast_client)

# Helpers shared by the tools (command line on CLI11, BVH recording, stick-figure PNG); not
# installed.
add_library(posecast_client_tools STATIC src/pose_recorder.cc src/stick_figure.cc src/tool_flags.cc)
target_include_directories(posecast_client_tools PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posecast_client_tools
    PUBLIC posecast::client PkgConfig::POSECAST_CAIRO CLI11::CLI11)
posecast_target_defaults(posecast_client_tools)

add_executable(posecast-sub tools/sub_main.cc)
target_link_libraries(posecast-sub PRIVATE posecast_client_tools nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast-sub)

add_executable(posecast-calibrate tools/calibrate_main.cc)
target_link_libraries(posecast-calibrate PRIVATE posecast_client_tools nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast-calibrate)

add_executable(posecast-actors tools/actors_main.cc)
target_link_libraries(posecast-actors PRIVATE posecast_client_tools nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast-actors)

add_executable(posecast-takes tools/takes_main.cc)
target_link_libraries(posecast-takes PRIVATE posecast_client_tools nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast-takes)

add_executable(posecast-bench tools/bench_main.cc)
target_link_libraries(posecast-bench PRIVATE posecast_client_tools nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast-bench)

# posecast-web, the live web viewer: client_sdk/web/ (docs/web.md).
add_subdirectory(web)

# The example a game developer copies; built with everything else so it cannot rot.
add_executable(posecast-example-game-client examples/game_client.cc)
target_link_libraries(posecast-example-game-client PRIVATE posecast::client)
posecast_target_defaults(posecast-example-game-client)
add_executable(posecast-example-c-client examples/c_client.c)
target_link_libraries(posecast-example-c-client PRIVATE posecast::client)

# ---- install -------------------------------------------------------------------------------
# The static SDK needs the core and proto archives at link time, so they join the export set.
set_target_properties(posecast_core PROPERTIES EXPORT_NAME core)
set_target_properties(posecast_proto PROPERTIES EXPORT_NAME proto)
install(TARGETS posecast_client posecast_core posecast_proto
    EXPORT posecast_clientTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS posecast-sub posecast-calibrate posecast-actors posecast-takes posecast-bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/core/include/posecast/core
    DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/posecast)
install(FILES examples/game_client.cc examples/c_client.c examples/CMakeLists.txt
    DESTINATION ${CMAKE_INSTALL_DATADIR}/posecast_client/examples)

# proto/ found gRPC either through its CMake package or pkg-config (its imported targets are
# not visible here, the cached choice is); the installed config repeats the same lookup.
if(POSECAST_GRPCXX STREQUAL "gRPC::grpc++")
  set(POSECAST_CLIENT_GRPC_FROM_PKGCONFIG OFF)
else()
  set(POSECAST_CLIENT_GRPC_FROM_PKGCONFIG ON)
endif()
set(POSECAST_CLIENT_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/posecast_client)
install(EXPORT posecast_clientTargets NAMESPACE posecast:: DESTINATION ${POSECAST_CLIENT_CMAKE_DIR})
configure_package_config_file(cmake/posecast_clientConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/posecast_clientConfig.cmake
    INSTALL_DESTINATION ${POSECAST_CLIENT_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/posecast_clientConfigVersion.cmake
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/posecast_clientConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/posecast_clientConfigVersion.cmake
    DESTINATION ${POSECAST_CLIENT_CMAKE_DIR})
configure_file(cmake/posecast_client.pc.in ${CMAKE_CURRENT_BINARY_DIR}/posecast_client.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/posecast_client.pc
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
# posecast-bridge (client_sdk/bridge) and the Python package (client_sdk/python).
include(bridge/bridge.cmake)
add_subdirectory(python)
