find_package(nlohmann_json 3 REQUIRED)

# The commands live in a library so that tests and other tools can call them in-process; the
# executable only forwards argv.
add_library(posecast_dbtools
  calibration_body.cc
  calibration_commands.cc
  commands.cc
  compare_command.cc
  eval_command.cc
  eval_outputs.cc
  export_commands.cc
  flags.cc
  generate_command.cc
  import_command.cc
  info_command.cc
  inputs.cc
  solve_command.cc)
add_library(posecast::dbtools ALIAS posecast_dbtools)
target_include_directories(posecast_dbtools PUBLIC ${PROJECT_SOURCE_DIR})
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
target_link_libraries(posecast_dbtools
  PUBLIC posecast::core posecast::synth nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::CAIRO posecast::agent_core)
posecast_target_defaults(posecast_dbtools)

add_executable(posecast-db main.cc)
target_link_libraries(posecast-db PRIVATE posecast::dbtools)
posecast_target_defaults(posecast-db)
