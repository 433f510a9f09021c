# libFuzzer targets. Configure a separate build with clang and -DPOSECAST_BUILD_FUZZERS=ON
# (scripts/fuzz.sh does this); each target is one <name>.cc here, with its seed corpus in
# corpus/<name>/ (docs/testing.md).
set(POSECAST_FUZZERS
  agent_recording_fuzzer
  amc_fuzzer
  asf_fuzzer
  bvh_fuzzer
  calibration_file_fuzzer
  calibration_recording_fuzzer
  database_fuzzer
  hid_report_fuzzer
  is900_fuzzer
  skeleton_model_fuzzer
  station_map_fuzzer
  tokens_fuzzer
  vmc_fuzzer)
# Every gRPC-free library the fuzz build has; a fuzzer links what it uses.
set(POSECAST_FUZZ_LIBS posecast::core)
foreach(lib posecast_is900 posecast_agent_core posecast_synth_formats posecast_tokens)
  if(TARGET ${lib})
    list(APPEND POSECAST_FUZZ_LIBS ${lib})
  endif()
endforeach()
foreach(name ${POSECAST_FUZZERS})
  add_executable(${name} ${name}.cc)
  posecast_target_defaults(${name})
  target_link_libraries(${name} PRIVATE ${POSECAST_FUZZ_LIBS})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
