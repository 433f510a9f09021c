# The Python package: client_sdk/python/posecast (hand-written) and its message and gRPC stub
# modules generated from proto/ by Debian's protoc and grpc_python_plugin (protobuf-compiler-
# grpc), assembled in build/client_sdk/python/ (put it on PYTHONPATH). Nothing generated is
# committed. Runs on Debian's python3-grpcio and python3-protobuf.
find_program(POSECAST_GRPC_PYTHON_PLUGIN grpc_python_plugin)
if(NOT Protobuf_PROTOC_EXECUTABLE)
  find_program(Protobuf_PROTOC_EXECUTABLE protoc REQUIRED)
endif()
if(NOT POSECAST_GRPC_PYTHON_PLUGIN)
  message(FATAL_ERROR "grpc_python_plugin not found (Debian: protobuf-compiler-grpc; scripts/setup.sh)")
endif()
set(POSECAST_PYTHON_OUT ${CMAKE_CURRENT_BINARY_DIR})
set(POSECAST_PROTO_DIR ${PROJECT_SOURCE_DIR}/proto)
set(generated
    ${POSECAST_PYTHON_OUT}/posecast/v1/posecast_pb2.py
    ${POSECAST_PYTHON_OUT}/posecast/v1/posecast_pb2_grpc.py
    ${POSECAST_PYTHON_OUT}/posecast/_health/health_pb2.py)
# The health messages are generated from their own folder so that their module is not
# grpc.health.v1, which would shadow grpcio's `grpc` package; the client calls Check directly.
add_custom_command(
  OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${POSECAST_PYTHON_OUT}/posecast/v1
          ${POSECAST_PYTHON_OUT}/posecast/_health
  COMMAND ${Protobuf_PROTOC_EXECUTABLE} -I ${POSECAST_PROTO_DIR}
          --python_out=${POSECAST_PYTHON_OUT} --grpc_out=${POSECAST_PYTHON_OUT}
          --plugin=protoc-gen-grpc=${POSECAST_GRPC_PYTHON_PLUGIN} posecast/v1/posecast.proto
  COMMAND ${Protobuf_PROTOC_EXECUTABLE} -I ${POSECAST_PROTO_DIR}/grpc/health/v1
          --python_out=${POSECAST_PYTHON_OUT}/posecast/_health health.proto
  COMMAND ${CMAKE_COMMAND} -E touch ${POSECAST_PYTHON_OUT}/posecast/v1/__init__.py
          ${POSECAST_PYTHON_OUT}/posecast/_health/__init__.py
  DEPENDS ${POSECAST_PROTO_DIR}/posecast/v1/posecast.proto
          ${POSECAST_PROTO_DIR}/grpc/health/v1/health.proto
  COMMENT "Generating the Python stubs of proto/ (protoc, grpc_python_plugin)"
  VERBATIM)
# The hand-written modules, copied beside the generated ones.
set(copied)
foreach(source posecast/__init__.py posecast/client.py examples/live_latency.py)
  add_custom_command(
    OUTPUT ${POSECAST_PYTHON_OUT}/${source}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/${source}
            ${POSECAST_PYTHON_OUT}/${source}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${source}
    VERBATIM)
  list(APPEND copied ${POSECAST_PYTHON_OUT}/${source})
endforeach()
add_custom_target(posecast_python ALL DEPENDS ${generated} ${copied})
