# agent_test: the sensor agent in one process — the gRPC-free core (station map, boresight,
# frame assembly and buffer, HID reports, recordings, replay, simulate, the reopening source,
# the run loop, VMC tracker input; data in tests/agent/data) and the sources over devices: HID through a link-time
# fake of hidapi (fake_hidapi.cc stands in for libhidapi), IS-900 against the is900 library's
# simulator on a real pty. posecast-agent as a process, against a real server, is in e2e_test
# (tests/CMakeLists.txt).
posecast_add_test(agent_test
  SOURCES core_frame_assembler_test.cc core_frame_buffer_test.cc core_hid_report_test.cc
          core_recording_test.cc core_reopening_source_test.cc core_replay_test.cc
          core_runner_test.cc core_simulate_test.cc core_station_map_test.cc
          core_vmc_input_test.cc
          agent_hid_test.cc agent_is900_test.cc fake_hidapi.cc
  LIBS posecast::agent posecast::agent_core posecast::is900 posecast::core
       nlohmann_json::nlohmann_json
  LABELS agent)
target_include_directories(agent_test PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(agent_test PRIVATE
    POSECAST_AGENT_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
