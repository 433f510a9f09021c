# Builds the examples against an installed SDK:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=/path/to/prefix && cmake --build build
cmake_minimum_required(VERSION 3.22)
project(posecast_client_examples LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(posecast_client REQUIRED)
add_executable(game_client game_client.cc)
target_link_libraries(game_client PRIVATE posecast::client)
add_executable(c_client c_client.c)
target_link_libraries(c_client PRIVATE posecast::client)
