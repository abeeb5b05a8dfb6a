# Tiny programs that use the installed libraries the usual way.
cmake_minimum_required(VERSION 3.25)
project(daa_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(daa 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE daa::daa)
# The detectors and the synthesiser (not in kernels-only installs).
find_package(daa 0.1 REQUIRED COMPONENTS synth detect)
add_executable(detect_consumer detect_main.cpp)
target_link_libraries(detect_consumer PRIVATE daa::detect daa::synth)
