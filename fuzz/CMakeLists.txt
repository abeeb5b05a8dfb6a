# fuzz/ - libFuzzer targets (clang: -fsanitize=fuzzer,address,undefined). Its own small
# project (scripts/fuzz builds it in build-fuzz): the library's sources with the reference
# backend only (no OpenCL, Vulkan or Halide: none of the targets launches a device) and the
# command sources the targets call, all instrumented.
cmake_minimum_required(VERSION 3.25)
project(daa_fuzz LANGUAGES CXX)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "libFuzzer needs clang: CXX=clang++ (scripts/fuzz sets it)")
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
get_filename_component(_src ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio ml calib3d)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

set(_san -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
# The library and command sources: instrumented for coverage, without libFuzzer's main.
file(GLOB _lib_sources ${_src}/host/src/*.cpp ${_src}/host/src/detect/*.cpp ${_src}/backends/reference/*.cpp)
file(GLOB _cli_sources ${_src}/apps/daa/*.cpp)
# main.cpp has main(); bench and demo need the benchmark harness and are not fuzzed.
list(FILTER _cli_sources EXCLUDE REGEX "/(main|cmd_bench|cmd_demo)\\.cpp$")
add_library(daa_fuzz_core STATIC ${_lib_sources} ${_cli_sources})
target_include_directories(daa_fuzz_core PUBLIC ${_src}/host/include ${_src} PRIVATE ${_src}/host/src)
target_compile_definitions(daa_fuzz_core PUBLIC DAA_VERSION_STRING="fuzz" DAA_SOURCE_DIR="${_src}")
target_compile_options(daa_fuzz_core PUBLIC ${_san} PRIVATE -fsanitize=fuzzer-no-link)
target_link_libraries(daa_fuzz_core PUBLIC ${OpenCV_LIBS} Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)

file(GLOB _targets ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(t ${_targets})
  get_filename_component(name ${t} NAME_WE)
  add_executable(${name} ${t})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE daa_fuzz_core -fsanitize=fuzzer ${_san})
endforeach()
