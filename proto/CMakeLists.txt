# posecast_proto: the .proto files and their generated C++ (messages + gRPC stubs), nothing else.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG QUIET)
# posecast_grpcxx_reflection: server reflection, as a plain target usable from any directory
# (imported targets are only visible where find_package ran).
add_library(posecast_grpcxx_reflection INTERFACE)
if(TARGET gRPC::grpc++)
  set(POSECAST_GRPCXX gRPC::grpc++)
  target_link_libraries(posecast_grpcxx_reflection INTERFACE gRPC::grpc++_reflection)
  if(TARGET gRPC::grpc_cpp_plugin)
    set(POSECAST_GRPC_CPP_PLUGIN $<TARGET_FILE:gRPC::grpc_cpp_plugin>)
  else()
    find_program(POSECAST_GRPC_CPP_PLUGIN_EXE grpc_cpp_plugin REQUIRED)
    set(POSECAST_GRPC_CPP_PLUGIN ${POSECAST_GRPC_CPP_PLUGIN_EXE})
  endif()
else()
  # Some distributions ship gRPC without its CMake package: fall back to pkg-config.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(POSECAST_PC_GRPCXX REQUIRED IMPORTED_TARGET grpc++)
  find_library(POSECAST_GRPCXX_REFLECTION_LIB grpc++_reflection REQUIRED)
  target_link_libraries(posecast_grpcxx_reflection INTERFACE ${POSECAST_GRPCXX_REFLECTION_LIB}
                        PkgConfig::POSECAST_PC_GRPCXX)
  set(POSECAST_GRPCXX PkgConfig::POSECAST_PC_GRPCXX)
  find_program(POSECAST_GRPC_CPP_PLUGIN_EXE grpc_cpp_plugin REQUIRED)
  set(POSECAST_GRPC_CPP_PLUGIN ${POSECAST_GRPC_CPP_PLUGIN_EXE})
endif()

set(POSECAST_PROTO_FILES
    posecast/v1/posecast.proto
    posecast/v1/cluster.proto
    grpc/health/v1/health.proto)
set(POSECAST_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${POSECAST_PROTO_OUT})

set(POSECAST_PROTO_SOURCES)
foreach(proto ${POSECAST_PROTO_FILES})
  string(REGEX REPLACE "\\.proto$" "" stem ${proto})
  set(outputs
      ${POSECAST_PROTO_OUT}/${stem}.pb.cc ${POSECAST_PROTO_OUT}/${stem}.pb.h
      ${POSECAST_PROTO_OUT}/${stem}.grpc.pb.cc ${POSECAST_PROTO_OUT}/${stem}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outputs}
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${POSECAST_PROTO_OUT}
      --grpc_out=${POSECAST_PROTO_OUT}
      --plugin=protoc-gen-grpc=${POSECAST_GRPC_CPP_PLUGIN}
      ${CMAKE_CURRENT_SOURCE_DIR}/${proto}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${proto}
    COMMENT "protoc ${proto}"
    VERBATIM)
  list(APPEND POSECAST_PROTO_SOURCES ${outputs})
endforeach()

add_library(posecast_proto ${POSECAST_PROTO_SOURCES})
add_library(posecast::proto ALIAS posecast_proto)
set_target_properties(posecast_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(posecast_proto PUBLIC
    $<BUILD_INTERFACE:${POSECAST_PROTO_OUT}>
    $<INSTALL_INTERFACE:include>)
target_link_libraries(posecast_proto PUBLIC protobuf::libprotobuf ${POSECAST_GRPCXX})
