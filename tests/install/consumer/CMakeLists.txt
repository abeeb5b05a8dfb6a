# A tiny program that uses the installed library the usual way.
cmake_minimum_required(VERSION 3.25)
project(daa_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(daa 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE daa::daa)
