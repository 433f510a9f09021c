# posecast_bridge: VMC / VRChat OSC / BVH-stream output of the SDK's poses (posecast::bridge),
# and the posecast-bridge tool over it. Not installed with the SDK.
find_package(CLI11 CONFIG REQUIRED)  # Debian: libcli11-dev (scripts/setup.sh)
add_library(posecast_bridge STATIC
    bridge/src/bridge.cc
    bridge/src/cmu_humanoid_map.cc
    bridge/src/humanoid.cc
    bridge/src/net.cc
    bridge/src/osc.cc
    bridge/src/vmc.cc)
add_library(posecast::bridge ALIAS posecast_bridge)
target_include_directories(posecast_bridge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bridge/include)
target_link_libraries(posecast_bridge PUBLIC posecast::client posecast::core
                      PRIVATE nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast_bridge)

add_executable(posecast-bridge tools/bridge_main.cc)
target_link_libraries(posecast-bridge PRIVATE posecast::bridge CLI11::CLI11)
posecast_target_defaults(posecast-bridge)
install(TARGETS posecast-bridge RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
