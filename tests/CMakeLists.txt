find_package(GTest QUIET)
set(DAA_GTEST_SOURCE_DIR /usr/src/googletest CACHE PATH "GoogleTest's sources, built when the target has no GoogleTest")
if(NOT GTest_FOUND AND EXISTS ${DAA_GTEST_SOURCE_DIR}/CMakeLists.txt)
  # No GoogleTest for this target (a cross build): build it from its sources (apt: googletest).
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  add_subdirectory(${DAA_GTEST_SOURCE_DIR} ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL SYSTEM)
elseif(NOT GTest_FOUND)
  message(FATAL_ERROR "GoogleTest not found (apt: libgtest-dev, or googletest's sources for a cross build)")
endif()
include(GoogleTest)

# The kernel suites: each runs on the reference and every backend built (harness.h).
# Every tests/test_*.cpp is part of it.
file(GLOB DAA_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
if(DAA_KERNELS_ONLY)
  # The detectors are not in a kernels-only library; tests that need OpenCV or image files
  # check DAA_KERNELS_ONLY.
  list(FILTER DAA_TEST_SOURCES EXCLUDE REGEX "/test_detect_[^/]*$")
endif()
# A build may compile only some suites (scripts/test-sanitizers: those it runs, to save CI
# the instrumented compile of the rest).
set(DAA_TEST_SOURCE_REGEX "" CACHE STRING "Only the tests/test_*.cpp whose path matches this regex (empty: all)")
if(DAA_TEST_SOURCE_REGEX)
  list(FILTER DAA_TEST_SOURCES INCLUDE REGEX "${DAA_TEST_SOURCE_REGEX}")
endif()
add_executable(daa_tests harness.cpp ${DAA_TEST_SOURCES})
target_compile_definitions(daa_tests PRIVATE DAA_DATA_DIR="${CMAKE_SOURCE_DIR}/data" DAA_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                           $<$<BOOL:${DAA_KERNELS_ONLY}>:DAA_KERNELS_ONLY=1>
                           $<$<TARGET_EXISTS:daa_backend_opencl>:DAA_HAS_OPENCL_BACKEND=1>
                           $<$<TARGET_EXISTS:daa_backend_halide>:DAA_HALIDE_TEST_HOOKS=1>)
# The library's parts, not libdaa: the suites reach internals libdaa does not export.
target_link_libraries(daa_tests PRIVATE ${DAA_PARTS} daa_internal daa_warnings GTest::gtest GTest::gtest_main
                      ${OpenCV_LIBS} Eigen3::Eigen nlohmann_json::nlohmann_json)
gtest_discover_tests(daa_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
# The OpenCL C sources compile warning-free (the backend builds them with -w at run time).
find_program(DAA_CLANG NAMES clang clang-14)
if(DAA_WITH_OPENCL AND DAA_CLANG)
  add_test(NAME kernels.opencl_sources COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kernels/test_opencl_sources.sh
                                               ${CMAKE_SOURCE_DIR} ${DAA_CLANG})
endif()
if(DAA_KERNELS_ONLY)
  return()  # no daa tool to test or install
endif()

# CLI tests: each tests/cli/*.sh runs against the built daa tool.
file(GLOB DAA_CLI_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_*.sh)
foreach(script ${DAA_CLI_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME cli.${name} COMMAND bash ${script} $<TARGET_FILE:daa_tool> ${CMAKE_SOURCE_DIR}/data)
  set_tests_properties(cli.${name} PROPERTIES TIMEOUT 600)
endforeach()

# `cmake --install` gives headers, library, tool, CMake package and pkg-config file: a tiny
# consumer is built against the installed tree both ways.
add_test(NAME install.consumer
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/test_install.sh ${CMAKE_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/install-check)
set_tests_properties(install.consumer PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
