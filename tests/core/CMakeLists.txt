# core_test: posecast::core (kinematics, rotations, sensor model, ASF/AMC/BVH, .pcdb, resampling,
# the procedural default), with the real corpus where it is present.
posecast_add_test(core_test
  SOURCES alloc_counter_test.cc amc_test.cc asf_test.cc bvh_roundtrip_data_test.cc bvh_test.cc
          compare_test.cc file_io_test.cc forward_kinematics_test.cc manifest_data_test.cc
          mirror_test.cc motion_database_test.cc motion_input_test.cc procedural_test.cc
          resample_test.cc rotation_test.cc sensor_model_test.cc sensor_signals_test.cc
          skeleton_test.cc timeline_test.cc test_util.cc
  LIBS posecast::core ZLIB::ZLIB
  LABELS core)
target_include_directories(core_test PRIVATE ${PROJECT_SOURCE_DIR}/tests)
