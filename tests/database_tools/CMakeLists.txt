# dbtools_test: posecast-db's subcommands (import, info, export, compare, generate, eval, solve,
# calibration), run as the posecast-db program.
posecast_add_test(dbtools_test
  SOURCES posecast_db_test.cc
  LIBS posecast::core posecast::is900 nlohmann_json::nlohmann_json
  LABELS tools)
target_compile_definitions(dbtools_test PRIVATE
    POSECAST_DB_TOOL="$<TARGET_FILE:posecast-db>" POSECAST_CPU_LEVEL="${POSECAST_CPU_LEVEL}")
add_dependencies(dbtools_test posecast-db)
