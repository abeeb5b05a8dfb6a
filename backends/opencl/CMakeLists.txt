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
daa_add_part(daa_backend_opencl
  ${CMAKE_CURRENT_SOURCE_DIR}/opencl_runtime.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/opencl_backend.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/morph.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/select.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/fit.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/horn_schunck.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/pyramid_flow.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/buffers.cpp)
daa_embed_opencl(daa_backend_opencl kMorphSource ${CMAKE_SOURCE_DIR}/kernels/morph/morph.cl)
daa_embed_opencl(daa_backend_opencl kSelectSource ${CMAKE_SOURCE_DIR}/kernels/select/select.cl)
daa_embed_opencl(daa_backend_opencl kFitSource ${CMAKE_SOURCE_DIR}/kernels/fit/fit.cl)
daa_embed_opencl(daa_backend_opencl kHornSchunckSource ${CMAKE_SOURCE_DIR}/kernels/horn_schunck/horn_schunck.cl)
daa_embed_opencl(daa_backend_opencl kPyramidFlowSource ${CMAKE_SOURCE_DIR}/kernels/pyramid_flow/pyramid_flow.cl)
# OpenCL 1.2 API only, so the host runs on every 1.2 driver (Mali, Adreno, PowerVR). PUBLIC:
# the tests that reach this backend's internals (tests/test_opencl.cpp) include its headers.
target_compile_definitions(daa_backend_opencl PUBLIC CL_TARGET_OPENCL_VERSION=120)
target_link_libraries(daa_backend_opencl PUBLIC OpenCL::OpenCL PRIVATE Eigen3::Eigen)
