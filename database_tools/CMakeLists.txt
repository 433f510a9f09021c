# posecast_dbtools: the posecast-db subcommands as a library (posecast/dbtools/commands.h), so
# that tests and other tools run them in-process; posecast-db only forwards argv. Offline: core,
# the synthesis engine and the IS-900 recording decoder, no gRPC.
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 2.1 CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)

add_library(posecast_dbtools
  src/calibration_body.cc
  src/calibration_commands.cc
  src/command_line.cc
  src/commands.cc
  src/compare_command.cc
  src/eval_command.cc
  src/eval_outputs.cc
  src/export_commands.cc
  src/generate_command.cc
  src/import_command.cc
  src/info_command.cc
  src/inputs.cc
  src/solve_command.cc)
add_library(posecast::dbtools ALIAS posecast_dbtools)
target_include_directories(posecast_dbtools
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posecast_dbtools
  PUBLIC posecast::core
  PRIVATE posecast::synth posecast::is900 nlohmann_json::nlohmann_json PkgConfig::CAIRO
          CLI11::CLI11)
posecast_target_defaults(posecast_dbtools)

add_executable(posecast-db main.cc)
target_link_libraries(posecast-db PRIVATE posecast::dbtools)
posecast_target_defaults(posecast-db)
