cmake_minimum_required(VERSION 3.22)
project(posecast VERSION 0.1.0 LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(POSECAST_BUILD_TESTS "Build the unit, integration and data-driven tests" ON)
option(POSECAST_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(POSECAST_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
message(STATUS "posecast: POSECAST_BUILD_TESTS=${POSECAST_BUILD_TESTS}")
message(STATUS "posecast: POSECAST_BUILD_BENCHMARKS=${POSECAST_BUILD_BENCHMARKS}")
message(STATUS "posecast: POSECAST_BUILD_FUZZERS=${POSECAST_BUILD_FUZZERS}")

# Sanitizer build of the tests (scripts/sanitize.sh): AddressSanitizer with LeakSanitizer and
# UndefinedBehaviorSanitizer on every posecast target; dependencies stay uninstrumented.
# (ThreadSanitizer is not offered: Debian's gRPC, Abseil and protobuf are not instrumented, so it
# cannot see their synchronisation and reports thousands of races inside every RPC.)
option(POSECAST_SANITIZE "Build every target with AddressSanitizer and UBSan" OFF)
message(STATUS "posecast: POSECAST_SANITIZE=${POSECAST_SANITIZE}")
if(POSECAST_SANITIZE)
  if(POSECAST_BUILD_FUZZERS)
    message(FATAL_ERROR "POSECAST_SANITIZE and POSECAST_BUILD_FUZZERS are separate builds")
  endif()
  # Eigen stops trusting malloc's 16-byte alignment under AddressSanitizer and frees through its
  # own aligned-free path, which breaks for matrices the uninstrumented Ceres allocated with plain
  # malloc (a false heap-buffer-overflow in ceres::GradientChecker). ASan's malloc is 16-aligned.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(PosecastHelpers)
include(PosecastCpuLevel)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(absl REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)

# Where the real mocap corpus lives (data-driven tests skip when it is absent).
set(POSECAST_SHARED_DATA "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder holding the real motion-capture corpus (MANIFEST.tsv, cmu/, bandai/)")

if(POSECAST_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "POSECAST_BUILD_FUZZERS needs clang (CXX=clang++)")
  endif()
  # Instrument every library for coverage; only the fuzzer executables link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# The components, in dependency order (docs/architecture.md; scripts/check_layering.py checks it):
#   core ← synth ← server;  core ← is900 ← agent;  proto ← client_sdk ← agent, tools;
#   core, synth, is900 ← database_tools.
# The fuzz build takes only the gRPC-free libraries: core, the synthesis engine's file formats
# (posecast_synth_formats), the IS-900 protocol and the server's token-file parser.
add_subdirectory(core)
option(POSECAST_BUILD_SYNTH "Build the synthesis engine (needs Ceres and FLANN)" ON)
if(POSECAST_BUILD_SYNTH)
  add_subdirectory(synth)
endif()
add_subdirectory(sensor_agent/is900)
if(POSECAST_BUILD_FUZZERS)
  include(server/tokens.cmake)
else()
  add_subdirectory(proto)
  add_subdirectory(client_sdk)
  if(POSECAST_BUILD_SYNTH)
    add_subdirectory(server)
    add_subdirectory(database_tools)
  endif()
endif()
# In the fuzz build: the agent's gRPC-free core only (sensor_agent/CMakeLists.txt).
add_subdirectory(sensor_agent)
if(POSECAST_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()

if(POSECAST_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
