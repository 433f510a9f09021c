# dbtools_test: posecast-db's subcommands (import, info, export, compare, generate, eval, solve,
# calibration), run in-process through posecast::dbtools (RunPosecastDb). The executable itself
# (its main() and the start-up CPU check: posecast_db_process_test.cc) is in e2e_test.
posecast_add_test(dbtools_test
  SOURCES posecast_db_test.cc
  LIBS posecast::dbtools posecast::core posecast::is900 nlohmann_json::nlohmann_json
  LABELS tools)
