# backends/opencl - the OpenCL 1.2 backend (PoCL in CI, embedded GPUs in the field).
find_package(OpenCL QUIET)
option(DAA_WITH_OPENCL "Build the OpenCL backend" ${OpenCL_FOUND})
if(NOT DAA_WITH_OPENCL)
  return()
endif()
if(NOT OpenCL_FOUND)
  message(FATAL_ERROR "DAA_WITH_OPENCL=ON but no OpenCL headers/library were found")
endif()

include(embed_opencl)
target_sources(daa_core PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/opencl_runtime.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/opencl_backend.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/morph_launcher.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/select_launcher.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/fit_launcher.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/horn_schunck_launcher.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/buffers.cpp)
daa_embed_opencl(daa_core kMorphSource ${CMAKE_SOURCE_DIR}/kernels/morph/morph.cl)
daa_embed_opencl(daa_core kSelectSource ${CMAKE_SOURCE_DIR}/kernels/select/select.cl)
daa_embed_opencl(daa_core kFitSource ${CMAKE_SOURCE_DIR}/kernels/fit/fit.cl)
daa_embed_opencl(daa_core kHornSchunckSource ${CMAKE_SOURCE_DIR}/kernels/horn_schunck/horn_schunck.cl)
# K5 (pyramid_flow_launcher.cpp)
target_sources(daa_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/pyramid_flow_launcher.cpp)
daa_embed_opencl(daa_core kPyramidFlowSource ${CMAKE_SOURCE_DIR}/kernels/pyramid_flow/pyramid_flow.cl)
target_include_directories(daa_core PRIVATE ${CMAKE_SOURCE_DIR})
# OpenCL 1.2 API only, so the host runs on every 1.2 driver (Mali, Adreno, PowerVR).
target_compile_definitions(daa_core PRIVATE DAA_WITH_OPENCL=1 CL_TARGET_OPENCL_VERSION=120)
target_link_libraries(daa_core PRIVATE OpenCL::OpenCL Eigen3::Eigen)
# Build-tree consumers (tests/test_opencl.cpp) see that this backend was compiled in.
target_compile_definitions(daa_core INTERFACE $<BUILD_INTERFACE:DAA_HAS_OPENCL_BACKEND=1>)
