# libFuzzer targets. Configure a separate build with clang and -DPOSECAST_BUILD_FUZZERS=ON
# (scripts/fuzz.sh does this); every *_fuzzer.cc here becomes one target.
file(GLOB POSECAST_FUZZERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzzer.cc)
# Every gRPC-free library the fuzz build has; a fuzzer links what it uses.
set(POSECAST_FUZZ_LIBS posecast::core)
foreach(lib posecast_is900 posecast_agent_core posecast_synth_formats posecast_tokens)
  if(TARGET ${lib})
    list(APPEND POSECAST_FUZZ_LIBS ${lib})
  endif()
endforeach()
foreach(source ${POSECAST_FUZZERS})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${POSECAST_FUZZ_LIBS})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
