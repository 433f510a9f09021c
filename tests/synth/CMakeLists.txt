# synth_test: posecast::synth (windows, KNN, local models, costs and their gradients, the MAP
# solve, the synthesiser, calibration and its file formats); tests/core's helpers and allocation
# counter come along.
posecast_add_test(synth_test
  SOURCES calibration_costs_test.cc calibration_file_test.cc calibration_recording_test.cc
          calibration_test.cc canonical_test.cc costs_test.cc features_test.cc knn_test.cc
          local_model_test.cc motion_quality_test.cc skeleton_model_test.cc solver_test.cc
          synthesizer_test.cc
          window_database_test.cc
          ${PROJECT_SOURCE_DIR}/tests/core/test_util.cc
          ${PROJECT_SOURCE_DIR}/tests/core/alloc_counter_test.cc
  LIBS posecast::synth ZLIB::ZLIB
  LABELS synth)
target_include_directories(synth_test PRIVATE ${PROJECT_SOURCE_DIR}/tests)
