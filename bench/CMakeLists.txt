# The benchmark harness as a library, linked into the daa tool (`daa bench`, apps/daa/cmd_bench.cpp).
# Every bench/*.cpp is part of it (one bench_<kernel>.cpp per kernel, the shared harness).
string(TOUPPER "${CMAKE_BUILD_TYPE}" DAA_BENCH_BUILD_TYPE_UPPER)  # the soak records the flags
file(GLOB DAA_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(daa_bench STATIC ${DAA_BENCH_SOURCES})
target_include_directories(daa_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(daa_bench PRIVATE
  DAA_BENCH_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
  DAA_BENCH_CXX_FLAGS="${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${DAA_BENCH_BUILD_TYPE_UPPER}}"
  DAA_BENCH_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  DAA_BENCH_DEFAULT_PYTHON="${CMAKE_SOURCE_DIR}/.venv/bin/python")
target_link_libraries(daa_bench PUBLIC ${DAA_LIBRARIES} nlohmann_json::nlohmann_json
                      PRIVATE daa_warnings ${OpenCV_LIBS} Eigen3::Eigen Threads::Threads)
