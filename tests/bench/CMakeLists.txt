# Google Benchmark programs (docs/benchmarks.md): core_bench, synth_bench, is900_bench, in
# build/tests/. They measure; they assert nothing and are not CTest tests.
find_package(benchmark REQUIRED)
posecast_add_bench(core_bench
  SOURCES core_acclaim_bench.cc core_bvh_bench.cc core_database_bench.cc core_kinematics_bench.cc
          core_sensor_bench.cc
  LIBS posecast::core)
if(TARGET posecast_synth)
  posecast_add_bench(synth_bench
    SOURCES synth_calibration_bench.cc synth_knn_bench.cc synth_local_model_bench.cc
            synth_pipeline_bench.cc synth_solver_bench.cc
    LIBS posecast::synth)
endif()
posecast_add_bench(is900_bench SOURCES agent_is900_bench.cc LIBS posecast::is900)
