cmake_minimum_required(VERSION 3.25)
project(daa VERSION 0.1.0 DESCRIPTION "Detect-and-avoid image kernels on every accelerator" LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(DAA_WERROR "Treat warnings as errors (CI turns this on)" OFF)
option(DAA_BUILD_TESTS "Build the test suite" ON)
# The kernels alone (context, reference and accelerated backends, their test suites), without
# OpenCV: no daa/io.h image files, detectors, benchmark or daa tool. For boards and cross
# builds that have no OpenCV (scripts/cross-aarch64).
option(DAA_KERNELS_ONLY "Build only the kernels library and its kernel tests (no OpenCV)" OFF)

include(GNUInstallDirs)
# The installed tool finds the installed library wherever the prefix is moved.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

if(NOT DAA_KERNELS_ONLY)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio ml calib3d)
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

# Warnings for our own targets only (-Wno-restrict: GCC 12 false positives in std::string).
add_library(daa_warnings INTERFACE)
target_compile_options(daa_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-missing-field-initializers -Wno-restrict
                       $<$<BOOL:${DAA_WERROR}>:-Werror>)

# ---------------------------------------------------------------- the libraries
# Four shared libraries, each with its own CMake target and pkg-config file:
#   libdaa         daa::daa     contexts, images, the kernels K1-K5, every backend
#   libdaa_synth   daa::synth   the synthetic scene generator (daa/synth.h)
#   libdaa_io      daa::io      image and flow files (daa/io.h; OpenCV)
#   libdaa_detect  daa::detect  the cascade and flow detectors, tracker, evaluation (daa/detect.h; OpenCV)
# Kernels-only builds (no OpenCV) have the first two. Each is linked from internal object
# libraries, its parts, compiled with hidden visibility: a library exports only what the
# public headers mark DAA_API (daa/export.h). daa_tests links the same parts directly and
# reaches internals (host/src/access.h) the libraries do not export. Each part compiles once.
add_library(daa_internal INTERFACE)  # what every part and the tests compile against
target_include_directories(daa_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/host/include ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(daa_internal INTERFACE DAA_VERSION_STRING="${PROJECT_VERSION}")
# daa_add_part(<name> <sources>...): one part of a library (and of daa_tests).
function(daa_add_part name)
  add_library(${name} OBJECT ${ARGN})
  set_target_properties(${name} PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  target_link_libraries(${name} PRIVATE daa_internal daa_warnings)
  set_property(GLOBAL APPEND PROPERTY DAA_PARTS ${name})
endfunction()
# daa_add_library(<target> <file name> <export name> PARTS <part>... [PUBLIC <library>...]):
# one installed shared library, lib<file name>.so, daa::<export name>.
function(daa_add_library target file_name export_name)
  cmake_parse_arguments(A "" "" "PARTS;PUBLIC" ${ARGN})
  add_library(${target} SHARED)
  add_library(daa::${export_name} ALIAS ${target})
  # INSTALL_RPATH $ORIGIN: each finds libdaa beside itself (lib/, a wheel's package folder).
  set_target_properties(${target} PROPERTIES OUTPUT_NAME ${file_name} EXPORT_NAME ${export_name} INSTALL_RPATH "$ORIGIN"
                        VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/host/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${target} PRIVATE ${A_PARTS} PUBLIC ${A_PUBLIC})
  # --no-undefined: a symbol a part needs and nothing defines fails this link, not a consumer's.
  # --exclude-libs: the static archives linked in (Halide's pipelines and runtime) stay internal.
  target_link_options(${target} PRIVATE -Wl,--no-undefined -Wl,--exclude-libs,ALL)
  set_property(GLOBAL APPEND PROPERTY DAA_LIBRARIES ${target})
endfunction()

daa_add_part(daa_host
  host/src/error.cpp
  host/src/image.cpp
  host/src/kernels.cpp
  host/src/context.cpp
  host/src/pipeline.cpp
  host/src/registry.cpp
  host/src/backend_support.cpp
  host/src/bands.cpp
  host/src/bands_pyramid.cpp
  backends/reference/reference_backend.cpp
  backends/reference/morph.cpp
  backends/reference/select.cpp
  backends/reference/fit.cpp
  backends/reference/horn_schunck.cpp
  backends/reference/pyramid_flow.cpp
  backends/reference/pyramid_primitives.cpp
  host/src/pyramid_flow.cpp
  host/src/context_pyramid_flow.cpp)
target_link_libraries(daa_host PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
# The argument checks (host/src/validate.h), linked into libdaa and libdaa_io: internal to each.
daa_add_part(daa_validate host/src/validate.cpp)
daa_add_part(daa_synth_part host/src/synth.cpp)
target_link_libraries(daa_synth_part PRIVATE nlohmann_json::nlohmann_json)
if(NOT DAA_KERNELS_ONLY)
  daa_add_part(daa_io_part host/src/io.cpp host/src/image_header.cpp host/src/io_flow.cpp)
  target_link_libraries(daa_io_part PRIVATE ${OpenCV_LIBS})
  daa_add_part(daa_detect_part
    host/src/detect/detect_util.cpp host/src/detect/hungarian.cpp host/src/detect/horizon.cpp
    host/src/detect/tracker.cpp host/src/detect/svm_lut.cpp host/src/detect/cascade.cpp host/src/detect/cascade_levels.cpp
    host/src/detect/flow_detector.cpp host/src/detect/eval.cpp)
  target_link_libraries(daa_detect_part PRIVATE ${OpenCV_LIBS} Eigen3::Eigen nlohmann_json::nlohmann_json)
endif()

# ---------------------------------------------------------------- accelerated backends
# Each backend folder adds its part, daa_backend_<name>, and exposes option DAA_WITH_<NAME>
# (ON when its dependencies are found). Only the registry is compiled knowing which were built.
set(DAA_BACKEND_PARTS "")
foreach(backend opencl vulkan halide)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/backends/${backend}/CMakeLists.txt)
    add_subdirectory(backends/${backend})
  endif()
  if(TARGET daa_backend_${backend})
    string(TOUPPER ${backend} _name)
    set_property(SOURCE host/src/registry.cpp APPEND PROPERTY COMPILE_DEFINITIONS DAA_WITH_${_name}=1)
    list(APPEND DAA_BACKEND_PARTS daa_backend_${backend})
  endif()
endforeach()

daa_add_library(daa_core daa daa PARTS daa_host daa_validate ${DAA_BACKEND_PARTS})
daa_add_library(daa_synth daa_synth synth PARTS daa_synth_part PUBLIC daa_core)
if(NOT DAA_KERNELS_ONLY)
  daa_add_library(daa_io daa_io io PARTS daa_io_part daa_validate PUBLIC daa_core)
  daa_add_library(daa_detect daa_detect detect PARTS daa_detect_part PUBLIC daa_core)
endif()
get_property(DAA_PARTS GLOBAL PROPERTY DAA_PARTS)
get_property(DAA_LIBRARIES GLOBAL PROPERTY DAA_LIBRARIES)

if(NOT DAA_KERNELS_ONLY)
  # -------------------------------------------------------------- the benchmark harness
  # OFF: no harness and no `daa bench` (scripts/test-sanitizers: its CLI tests do not bench,
  # and the harness is a fifth of that build).
  option(DAA_BUILD_BENCH "the benchmark harness and daa bench" ON)
  if(DAA_BUILD_BENCH)
    add_subdirectory(bench)
  endif()

  # -------------------------------------------------------------- the daa tool
  # Every apps/daa/*.cpp is part of the tool (one file per command).
  file(GLOB DAA_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/apps/daa/*.cpp)
  if(NOT DAA_BUILD_BENCH)
    list(FILTER DAA_CLI_SOURCES EXCLUDE REGEX "/cmd_bench\\.cpp$")
  endif()
  add_executable(daa_tool ${DAA_CLI_SOURCES})
  set_target_properties(daa_tool PROPERTIES OUTPUT_NAME daa RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  target_compile_definitions(daa_tool PRIVATE DAA_VERSION_STRING="${PROJECT_VERSION}"
                                              $<$<BOOL:${DAA_BUILD_BENCH}>:DAA_BUILD_BENCH>)
  target_link_libraries(daa_tool PRIVATE ${DAA_LIBRARIES} daa_warnings ${OpenCV_LIBS} nlohmann_json::nlohmann_json
                                         $<$<BOOL:${DAA_BUILD_BENCH}>:daa_bench>)
endif()

# ---------------------------------------------------------------- install and package
include(cmake/install.cmake)

if(DAA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# ---------------------------------------------------------------- the Python package
# ON when the venv (DAA_VENV or ./.venv, what scripts/bootstrap makes) has nanobind, or when
# scikit-build-core drives the build (pip install . / pip wheel .).
if(NOT DAA_KERNELS_ONLY)
  if(NOT DEFINED Python_EXECUTABLE)
    if(DEFINED ENV{DAA_VENV} AND EXISTS $ENV{DAA_VENV}/bin/python)
      set(Python_EXECUTABLE $ENV{DAA_VENV}/bin/python)
    elseif(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/.venv/bin/python)
      set(Python_EXECUTABLE ${CMAKE_CURRENT_SOURCE_DIR}/.venv/bin/python)
    endif()
  endif()
  set(DAA_NANOBIND_DIR "")
  if(DEFINED Python_EXECUTABLE)
    execute_process(COMMAND ${Python_EXECUTABLE} -m nanobind --cmake_dir OUTPUT_VARIABLE DAA_NANOBIND_DIR
                    OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  endif()
  set(daa_python_default OFF)
  if(DAA_NANOBIND_DIR)
    set(daa_python_default ON)
  endif()
  option(DAA_WITH_PYTHON "Build the Python package (needs nanobind in the venv)" ${daa_python_default})
  if(DAA_WITH_PYTHON)
    add_subdirectory(python)
  endif()
endif()
