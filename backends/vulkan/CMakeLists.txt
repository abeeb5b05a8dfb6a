# backends/vulkan - the Vulkan compute backend (issue 4). GLSL 450 kernels under kernels/
# are compiled to SPIR-V at build time, checked by spirv-val and embedded as
# std::array<uint32_t, N> headers generated into the build folder.
find_package(Vulkan QUIET COMPONENTS glslangValidator)
find_program(DAA_SPIRV_VAL spirv-val)
set(_daa_vk_found OFF)
if(Vulkan_FOUND AND Vulkan_GLSLANG_VALIDATOR_EXECUTABLE AND DAA_SPIRV_VAL)
  set(_daa_vk_found ON)
endif()
option(DAA_WITH_VULKAN "Build the Vulkan compute backend" ${_daa_vk_found})
if(NOT DAA_WITH_VULKAN)
  return()
endif()
if(NOT _daa_vk_found)
  message(FATAL_ERROR "DAA_WITH_VULKAN=ON needs the Vulkan loader and headers, glslangValidator and spirv-val")
endif()

set(_kernels ${PROJECT_SOURCE_DIR}/kernels)
set(_gen ${CMAKE_CURRENT_BINARY_DIR}/spirv)
file(MAKE_DIRECTORY ${_gen})

# daa_vulkan_shader(<name> <source>): <name>.spv -> spirv/<name>.h with kSpirv_<name>.
set(_daa_vk_headers)
function(daa_vulkan_shader name src)
  set(spv ${_gen}/${name}.spv)
  set(hdr ${_gen}/${name}.h)
  add_custom_command(
    OUTPUT ${hdr}
    COMMAND ${Vulkan_GLSLANG_VALIDATOR_EXECUTABLE} -V --target-env vulkan1.1 --quiet -o ${spv} ${src}
    COMMAND ${DAA_SPIRV_VAL} --target-env vulkan1.1 ${spv}
    COMMAND ${CMAKE_COMMAND} -DSPV=${spv} -DHDR=${hdr} -DNAME=${name} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_spirv.cmake
    DEPENDS ${src} ${CMAKE_CURRENT_SOURCE_DIR}/embed_spirv.cmake
    COMMENT "SPIR-V ${name} (glslangValidator, spirv-val)"
    VERBATIM)
  set(_daa_vk_headers ${_daa_vk_headers} ${hdr} PARENT_SCOPE)
endfunction()

daa_vulkan_shader(morph ${_kernels}/morph/morph.comp)
daa_vulkan_shader(select ${_kernels}/select/select.comp)
daa_vulkan_shader(fit ${_kernels}/fit/fit.comp)
daa_vulkan_shader(horn_schunck_derivatives ${_kernels}/horn_schunck/horn_schunck_derivatives.comp)
daa_vulkan_shader(horn_schunck ${_kernels}/horn_schunck/horn_schunck.comp)
daa_vulkan_shader(horn_schunck_jacobi ${_kernels}/horn_schunck/horn_schunck_jacobi.comp)
daa_vulkan_shader(horn_schunck_fused ${_kernels}/horn_schunck/horn_schunck_fused.comp)
daa_vulkan_shader(horn_schunck_finish ${_kernels}/horn_schunck/horn_schunck_finish.comp)
daa_vulkan_shader(pyramid_flow ${_kernels}/pyramid_flow/pyramid_flow.comp)

add_custom_target(daa_vulkan_spirv DEPENDS ${_daa_vk_headers})

daa_add_part(daa_backend_vulkan
  ${CMAKE_CURRENT_SOURCE_DIR}/vk_loader.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/vk_device.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/vulkan_backend.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/morph.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/select.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/fit.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/horn_schunck.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/pyramid_flow.cpp
  ${_daa_vk_headers})
add_dependencies(daa_backend_vulkan daa_vulkan_spirv)
# Headers only: the loader is dlopen()ed at run time (vk_loader.cpp), so the library loads
# and runs its other backends on a machine without libvulkan.so.1. PUBLIC: tests/test_vulkan.cpp
# includes this backend's headers.
target_include_directories(daa_backend_vulkan PUBLIC ${CMAKE_CURRENT_BINARY_DIR} ${Vulkan_INCLUDE_DIRS})
target_link_libraries(daa_backend_vulkan PRIVATE ${CMAKE_DL_LIBS})

# Storage-buffer access micro-benchmark, Vulkan against OpenCL (README, "Why lavapipe is
# slower than PoCL"). Built on request only: cmake --build build --target daa_vk_access_bench
find_package(OpenCL QUIET)
if(TARGET Vulkan::Vulkan AND OpenCL_FOUND)
  add_executable(daa_vk_access_bench EXCLUDE_FROM_ALL microbench/access_bench.cpp)
  target_link_libraries(daa_vk_access_bench PRIVATE daa_warnings Vulkan::Vulkan OpenCL::OpenCL)
  target_compile_definitions(daa_vk_access_bench PRIVATE DAA_GLSLANG="${Vulkan_GLSLANG_VALIDATOR_EXECUTABLE}"
                                                         CL_TARGET_OPENCL_VERSION=120)
endif()
