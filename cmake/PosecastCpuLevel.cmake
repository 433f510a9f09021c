# The CPU level the synthesis engine is compiled for (POSECAST_CPU):
#   auto      x86-64-v3 when the build machine has it (AVX2, FMA, BMI2: Intel Haswell, AMD
#             Excavator and newer), else baseline — the default;
#   x86-64-v3 always (for images built on one machine and run on another);
#   baseline  the compiler's default (x86-64), for older CPUs;
#   native    the build machine's CPU (-march=native), for binaries that never leave it.
# Every posecast target gets the level (fuzzers: baseline): Eigen objects pass between core, the
# synthesis engine, the service and the tools, and Eigen's heap storage differs between levels
# (at v3 it aligns to 32 bytes by hand, at baseline it takes plain malloc), so mixing levels frees
# memory with the wrong allocator. Eigen's GEMM, eigen-solvers and the KNN distances use 256-bit
# FMA at v3 (synthesis step −22 %, 1 × 8 end-to-end p50 2.17 → 1.85 ms; docs/performance.md "CPU
# level"). Debian's Ceres is built for baseline: EIGEN_MAX_ALIGN_BYTES=16 keeps the layout of
# fixed-size Eigen types (Ceres's Jets) what it was compiled with — Eigen's documented way to mix
# AVX code with SSE-built libraries — and our code hands Ceres only raw arrays; the tests check
# gradients themselves rather than through ceres::GradientChecker's ProbeResults (matrices Ceres
# allocates, which freeing here would crash). A game or a capture PC older than the build
# machine's CPU level needs a build with -DPOSECAST_CPU=baseline (the client SDK, the agent).
# A program built for v3 checks the CPU before anything else runs (core/cpu_check) and exits
# with a message naming the fix instead of dying of an illegal instruction.
set(POSECAST_CPU "auto" CACHE STRING "CPU level to compile for: auto, x86-64-v3, baseline, native")
set_property(CACHE POSECAST_CPU PROPERTY STRINGS auto x86-64-v3 baseline native)

set(POSECAST_CPU_LEVEL baseline)
if(POSECAST_BUILD_FUZZERS OR NOT CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64)$")
  set(POSECAST_CPU_LEVEL baseline)
elseif(POSECAST_CPU STREQUAL "auto")
  if(NOT DEFINED POSECAST_BUILD_HOST_HAS_X86_64_V3)
    try_run(_posecast_v3_run _posecast_v3_compiled ${CMAKE_BINARY_DIR}/cpu_level_probe
            ${PROJECT_SOURCE_DIR}/core/cpu_check/probe.cc
            CMAKE_FLAGS "-DINCLUDE_DIRECTORIES=${PROJECT_SOURCE_DIR}/core/cpu_check"
            RUN_OUTPUT_VARIABLE _posecast_v3_output)
    if(_posecast_v3_compiled AND _posecast_v3_run EQUAL 0)
      set(_posecast_v3 ON)
    else()
      set(_posecast_v3 OFF)
    endif()
    set(POSECAST_BUILD_HOST_HAS_X86_64_V3 ${_posecast_v3} CACHE INTERNAL "")
  endif()
  if(POSECAST_BUILD_HOST_HAS_X86_64_V3)
    set(POSECAST_CPU_LEVEL x86-64-v3)
  endif()
elseif(POSECAST_CPU MATCHES "^(x86-64-v3|baseline|native)$")
  set(POSECAST_CPU_LEVEL ${POSECAST_CPU})
else()
  message(FATAL_ERROR "POSECAST_CPU=${POSECAST_CPU}: expected auto, x86-64-v3, baseline or native")
endif()
message(STATUS "posecast: POSECAST_CPU=${POSECAST_CPU} (compiling for ${POSECAST_CPU_LEVEL})")

if(POSECAST_CPU_LEVEL STREQUAL "native")
  add_compile_options(-march=native)
elseif(NOT POSECAST_CPU_LEVEL STREQUAL "baseline")
  add_compile_options(-march=${POSECAST_CPU_LEVEL})
endif()
if(NOT POSECAST_CPU_LEVEL STREQUAL "baseline")
  add_compile_definitions(EIGEN_MAX_ALIGN_BYTES=16)
endif()

# posecast_cpu_check(TARGET): at x86-64-v3, TARGET (core) carries the start-up CPU check, compiled
# for baseline, and every program that links TARGET links it (an undefined-symbol request pulls
# the object out of the static library).
# POSECAST_CPU_CHECK_LINK_FLAG is the same request for pkg-config's Libs.
set(POSECAST_CPU_CHECK_LINK_FLAG "")
if(POSECAST_CPU_LEVEL STREQUAL "x86-64-v3")
  set(POSECAST_CPU_CHECK_LINK_FLAG "-Wl,--undefined=posecast_cpu_check_anchor")
endif()
function(posecast_cpu_check target)
  if(NOT POSECAST_CPU_LEVEL STREQUAL "x86-64-v3")
    return()
  endif()
  set(check ${PROJECT_SOURCE_DIR}/core/cpu_check/cpu_check.cc)
  target_sources(${target} PRIVATE ${check})
  set_source_files_properties(${check} PROPERTIES COMPILE_OPTIONS "-march=x86-64;-mtune=generic")
  target_link_options(${target} INTERFACE "LINKER:--undefined=posecast_cpu_check_anchor")
endfunction()
