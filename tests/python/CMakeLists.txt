# The Python package (client_sdk/python) against the real posecast-server, on Debian's python3
# with python3-grpcio, python3-protobuf and python3-numpy (scripts/setup.sh): a real-process
# test of its own for those programs (tests/CMakeLists.txt).
if(TARGET posecast_python AND TARGET posecast-server AND TARGET posecast-agent)
  add_test(NAME PythonClientTest
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python_client_test.py)
  set_tests_properties(PythonClientTest PROPERTIES LABELS "client;interop;e2e" TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/client_sdk/python;POSECAST_SERVER_BIN=$<TARGET_FILE:posecast-server>;POSECAST_AGENT_BIN=$<TARGET_FILE:posecast-agent>;POSECAST_PYTHON_EXAMPLE=${PROJECT_BINARY_DIR}/client_sdk/python/examples/live_latency.py")
endif()
