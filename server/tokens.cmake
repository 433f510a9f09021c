# posecast_tokens: the bearer-token file parser and its grants. gRPC-free, so that the fuzz build
# (which has no gRPC) has it too (tests/fuzz/tokens_fuzzer.cc); posecast_service links it.
add_library(posecast_tokens ${CMAKE_CURRENT_LIST_DIR}/src/tokens.cc)
target_include_directories(posecast_tokens PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_LIST_DIR}/include>)
target_link_libraries(posecast_tokens PUBLIC posecast::core absl::status absl::statusor)
posecast_target_defaults(posecast_tokens)
