# posecast_synth: the synthesis engine (posecast::synth): heading-invariant windows, the KNN
# index, the local models (ours, the paper's, LPCA, LPCR, IK), the MAP solve and its cost
# functors, the per-actor synthesiser, calibration and evaluation. Used online by the server and
# offline by posecast-db; no gRPC or Protobuf.
#
# Its file formats (calibration recordings and results, skeleton models) need only core, Eigen
# and JSON: their own library, posecast_synth_formats, so that the fuzz build has the parsers
# without compiling the solver, Ceres and FLANN under the sanitizers.
find_package(nlohmann_json 3 REQUIRED)
add_library(posecast_synth_formats
  src/calibration_file.cc
  src/calibration_recording.cc
  src/skeleton_model.cc)
target_include_directories(posecast_synth_formats PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# PUBLIC: calibration_file_json.h hands nlohmann::json to the writers of calibration files.
target_link_libraries(posecast_synth_formats PUBLIC posecast::core nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast_synth_formats)
if(POSECAST_BUILD_FUZZERS)
  return()
endif()

find_package(Ceres REQUIRED)
find_path(FLANN_INCLUDE_DIR flann/flann.hpp REQUIRED)
find_library(LZ4_LIBRARY lz4 REQUIRED)

add_library(posecast_synth
  src/calibration.cc
  src/calibration_costs.cc
  src/calibration_problem.cc
  src/calibration_file_writer.cc
  src/calibration_simulation.cc
  src/canonical.cc
  src/costs_prior_cost.cc
  src/costs_sensor_orientation_cost.cc
  src/costs_sensor_position_cost.cc
  src/evaluation.cc
  src/features.cc
  src/motion_quality.cc
  src/knn.cc
  src/local_model.cc
  src/so3.cc
  src/solver.cc
  src/synthesizer.cc
  src/window_database.cc)
add_library(posecast::synth ALIAS posecast_synth)
target_include_directories(posecast_synth PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(posecast_synth SYSTEM PRIVATE ${FLANN_INCLUDE_DIR})
target_link_libraries(posecast_synth PUBLIC posecast::core posecast_synth_formats Ceres::ceres
  PRIVATE ${LZ4_LIBRARY})
posecast_target_defaults(posecast_synth)
