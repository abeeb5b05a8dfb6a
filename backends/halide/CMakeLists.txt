# backends/halide - Halide AOT backends. Generators (kernels/<kernel>/*_generator.cpp) run on
# the build host and emit static libraries; libdaa links those and one Halide runtime, never
# libHalide (no JIT in a process that also loads PoCL: their LLVMs clash).
#
# Halide: the pip wheel halide==21.0.0 that scripts/bootstrap installs into .venv ships the
# C++ SDK (Halide.h, libHalide.so, libHalide_GenGen.a, the autoscheduler plugins). Its CMake
# package (HalideConfig.cmake, add_halide_library) needs CMake >= 3.28 and Debian 12 has
# 3.25, so this file drives the generators itself (daa_halide_library below does what
# add_halide_library does for our case: multi-target static library + header, one shared
# runtime). -DHalide_DIR=<prefix>/lib64/cmake/Halide (or -DDAA_HALIDE_ROOT=<prefix>) picks
# another installation.
file(GLOB _daa_halide_hints ${PROJECT_SOURCE_DIR}/.venv/lib/python3*/site-packages/halide)
if(Halide_DIR)
  get_filename_component(_hd "${Halide_DIR}/../../.." ABSOLUTE)
  list(PREPEND _daa_halide_hints ${_hd})
endif()
# The SDK is the build host's (a cross build's target tree has none): not re-rooted.
find_path(DAA_HALIDE_ROOT include/Halide.h HINTS ${_daa_halide_hints} NO_DEFAULT_PATH NO_CMAKE_FIND_ROOT_PATH)
set(_found OFF)
if(DAA_HALIDE_ROOT AND EXISTS ${DAA_HALIDE_ROOT}/lib64/libHalide.so AND EXISTS ${DAA_HALIDE_ROOT}/lib64/libHalide_GenGen.a)
  set(_found ON)
endif()
option(DAA_WITH_HALIDE "Build the Halide backends (needs Halide 21's SDK)" ${_found})
if(NOT DAA_WITH_HALIDE)
  return()
endif()
if(NOT _found)
  message(FATAL_ERROR "DAA_WITH_HALIDE=ON but no Halide SDK found (set DAA_HALIDE_ROOT or Halide_DIR)")
endif()
message(STATUS "Halide SDK: ${DAA_HALIDE_ROOT}")
set(_hl_lib ${DAA_HALIDE_ROOT}/lib64)
set(_k ${PROJECT_SOURCE_DIR}/kernels)
set(_out ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${_out})

# A second build of the same sources (scripts/test-sanitizers) links the pipelines another
# build generated instead of running the generators again (~7 CPU-minutes each):
# -DDAA_HALIDE_PREBUILT_DIR=<that build>/backends/halide. Only the generated archives and
# headers are read from there; nothing is written into it.
set(DAA_HALIDE_PREBUILT_DIR "" CACHE PATH "backends/halide folder of a build whose generated pipelines to link")
set(_gen ${_out})  # where the generated archives and headers are
if(DAA_HALIDE_PREBUILT_DIR)
  set(_gen ${DAA_HALIDE_PREBUILT_DIR}/generated)
  if(NOT EXISTS ${_gen}/daa_halide_runtime.a)
    message(FATAL_ERROR "DAA_HALIDE_PREBUILT_DIR: ${_gen}/daa_halide_runtime.a not found (build that folder first)")
  endif()
  message(STATUS "Halide: linking the pipelines generated in ${_gen}")
endif()

# ---------------------------------------------------------------- generators (build host)
# A cross build cannot run generators it compiles: it runs those of a host build instead,
# -DDAA_HALIDE_GENERATOR_DIR=<host build>/backends/halide (scripts/cross-aarch64).
set(DAA_HALIDE_GENERATOR_DIR "" CACHE PATH "Folder with daa_<kernel>.generator built for the build host (cross builds)")
if(CMAKE_CROSSCOMPILING AND NOT DAA_HALIDE_GENERATOR_DIR)
  message(FATAL_ERROR "A cross build runs the Halide generators of a host build: set DAA_HALIDE_GENERATOR_DIR "
                      "(see scripts/cross-aarch64) or DAA_WITH_HALIDE=OFF")
endif()
foreach(gen morph select fit horn_schunck pyramid_flow)
  if(DAA_HALIDE_PREBUILT_DIR)
    break()  # no generator runs
  endif()
  if(DAA_HALIDE_GENERATOR_DIR)
    add_executable(daa_${gen}.generator IMPORTED)
    set_target_properties(daa_${gen}.generator PROPERTIES IMPORTED_LOCATION ${DAA_HALIDE_GENERATOR_DIR}/daa_${gen}.generator)
    continue()
  endif()
  add_executable(daa_${gen}.generator ${_k}/${gen}/${gen}_generator.cpp)
  target_include_directories(daa_${gen}.generator SYSTEM PRIVATE ${DAA_HALIDE_ROOT}/include)
  target_link_libraries(daa_${gen}.generator PRIVATE daa_warnings ${_hl_lib}/libHalide_GenGen.a ${_hl_lib}/libHalide.so
                        ${CMAKE_DL_LIBS} Threads::Threads)
  # The generators load libHalide.so from the SDK's lib64.
  set_target_properties(daa_${gen}.generator PROPERTIES BUILD_RPATH "${_hl_lib}" CXX_STANDARD 17)
endforeach()

# ---------------------------------------------------------------- host CPU targets
# One multi-target library per kernel: Halide's wrapper picks the first target the CPU can
# run (halide_can_use_target_features), so one binary runs AVX-512 where the CPU has it,
# AVX2 elsewhere, plain x86-64 as the last resort. Every pipeline takes a user_context (the
# error handler reports into the launcher's call) and shares one runtime.
# 64-bit ARM (cross or native): plain ARMv8-A with NEON runs on every aarch64 board.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  set(_cpu_targets arm-64-linux)
else()
  set(_cpu_targets x86-64-linux-avx512_skylake x86-64-linux-avx2 x86-64-linux)
endif()
set(DAA_HALIDE_CPU_TARGETS ${_cpu_targets} CACHE STRING "Halide targets of the 'halide' backend, most specific first")
set(_features user_context-no_runtime)

set(DAA_HALIDE_ARCHIVES "")
set(DAA_HALIDE_HEADERS "")
# daa_halide_library(<name> <kernel folder> <generator> [TARGETS ...] [PARAMS ...] [AUTOSCHEDULER <name>])
function(daa_halide_library name kernel gen)
  cmake_parse_arguments(A "" "AUTOSCHEDULER" "TARGETS;PARAMS" ${ARGN})
  if(NOT A_TARGETS)
    set(A_TARGETS ${DAA_HALIDE_CPU_TARGETS})
  endif()
  list(TRANSFORM A_TARGETS APPEND "-${_features}")
  list(JOIN A_TARGETS "," targets)
  set(plugin "")
  if(A_AUTOSCHEDULER)
    string(TOLOWER ${A_AUTOSCHEDULER} lower)
    set(plugin -p ${_hl_lib}/libautoschedule_${lower}.so autoscheduler=${A_AUTOSCHEDULER})
  endif()
  if(DAA_HALIDE_PREBUILT_DIR)
    if(NOT EXISTS ${_gen}/${name}.a OR NOT EXISTS ${_gen}/${name}.h)
      message(FATAL_ERROR "DAA_HALIDE_PREBUILT_DIR: ${_gen}/${name}.a or .h not found (built with other options?)")
    endif()
    set(DAA_HALIDE_ARCHIVES ${DAA_HALIDE_ARCHIVES} ${_gen}/${name}.a PARENT_SCOPE)
    set(DAA_HALIDE_HEADERS ${DAA_HALIDE_HEADERS} ${name}.h PARENT_SCOPE)
    return()
  endif()
  add_custom_command(
    OUTPUT ${_out}/${name}.a ${_out}/${name}.h
    COMMAND daa_${kernel}.generator -g ${gen} -f ${name} -o ${_out} -e static_library,c_header
            target=${targets} ${plugin} ${A_PARAMS}
    DEPENDS daa_${kernel}.generator
    COMMENT "Halide: ${name} (${gen} ${A_PARAMS} ${A_AUTOSCHEDULER})" VERBATIM)
  set(DAA_HALIDE_ARCHIVES ${DAA_HALIDE_ARCHIVES} ${_out}/${name}.a PARENT_SCOPE)
  set(DAA_HALIDE_HEADERS ${DAA_HALIDE_HEADERS} ${name}.h PARENT_SCOPE)
endfunction()

# The one runtime (thread pool, allocator, error reporting) every CPU pipeline links.
list(GET DAA_HALIDE_CPU_TARGETS -1 _base)
if(NOT DAA_HALIDE_PREBUILT_DIR)
  add_custom_command(OUTPUT ${_out}/daa_halide_runtime.a
                     COMMAND daa_morph.generator -r daa_halide_runtime -o ${_out} -e static_library target=${_base}-user_context
                     DEPENDS daa_morph.generator COMMENT "Halide: runtime (${_base})" VERBATIM)
endif()

# Every library the launchers use, for one target set: daa_hl_<prefix><kernel>_<type>.
# K4 sweeps: `fused` sweeps per call (on the CPU in tiles with a halo of fused (jacobi) or
# 4*fused (colour orders) pixels); fused=1 is the untiled definition the tests compare
# against. The counts are the launchers' kFusedJacobi / kFusedColour.
macro(daa_halide_kernel_set prefix targets)
  foreach(_t u8:uint8 u16:uint16 f32:float32)
    string(REPLACE ":" ";" _t ${_t})
    list(GET _t 0 _s)
    list(GET _t 1 _ht)
    daa_halide_library(daa_hl_${prefix}morph_${_s} morph morph TARGETS ${targets} PARAMS input.type=${_ht} ${ARGN})
    daa_halide_library(daa_hl_${prefix}select_${_s} select select TARGETS ${targets} PARAMS response.type=${_ht} ${ARGN})
    daa_halide_library(daa_hl_${prefix}hs_derivs_${_s} horn_schunck hs_derivs TARGETS ${targets}
                       PARAMS i1.type=${_ht} i2.type=${_ht} ${ARGN})
    daa_halide_library(daa_hl_${prefix}fit_${_s} fit fit TARGETS ${targets} PARAMS frame.type=${_ht} ${ARGN})
  endforeach()
  foreach(_v jacobi gauss_seidel sor)
    daa_halide_library(daa_hl_${prefix}hs_${_v}_1 horn_schunck hs_iterate TARGETS ${targets} PARAMS variant=${_v} fused=1 ${ARGN})
  endforeach()
  daa_halide_library(daa_hl_${prefix}hs_jacobi_f horn_schunck hs_iterate TARGETS ${targets} PARAMS variant=jacobi fused=8 ${ARGN})
  daa_halide_library(daa_hl_${prefix}hs_gauss_seidel_f horn_schunck hs_iterate TARGETS ${targets}
                     PARAMS variant=gauss_seidel fused=2 ${ARGN})
  daa_halide_library(daa_hl_${prefix}hs_sor_f horn_schunck hs_iterate TARGETS ${targets} PARAMS variant=sor fused=2 ${ARGN})
  # K5's steps (kernels/pyramid_flow); the sweeps are hs_iterate above.
  foreach(_t u8:uint8 u16:uint16 f32:float32)
    string(REPLACE ":" ";" _t ${_t})
    list(GET _t 0 _s)
    list(GET _t 1 _ht)
    daa_halide_library(daa_hl_${prefix}pf_range_${_s} pyramid_flow pf_range TARGETS ${targets}
                       PARAMS a.type=${_ht} b.type=${_ht} ${ARGN})
    daa_halide_library(daa_hl_${prefix}pf_normalise_${_s} pyramid_flow pf_normalise TARGETS ${targets}
                       PARAMS in.type=${_ht} ${ARGN})
  endforeach()
  daa_halide_library(daa_hl_${prefix}pf_blur_rows pyramid_flow pf_blur TARGETS ${targets} PARAMS columns=false ${ARGN})
  daa_halide_library(daa_hl_${prefix}pf_blur_cols pyramid_flow pf_blur TARGETS ${targets} PARAMS columns=true ${ARGN})
  foreach(_step reduce prolong gradient warp rden)
    daa_halide_library(daa_hl_${prefix}pf_${_step} pyramid_flow pf_${_step} TARGETS ${targets} PARAMS ${ARGN})
  endforeach()
endmacro()
daa_halide_kernel_set("" "${DAA_HALIDE_CPU_TARGETS}")
# K4's colour orders on small frames, CPU only: kUntiledColour full-image sweeps per call
# with the planes kept between them (the GPU targets' plain path is one sweep per call).
foreach(_v gauss_seidel sor)
  daa_halide_library(daa_hl_hs_${_v}_u horn_schunck hs_iterate PARAMS variant=${_v} fused=4 tiled=false)
endforeach()
# K2's threshold pass, CPU only: the CPU launcher tests the window on the host inside the runs
# it marks (a GPU keeps the whole test on the device).
foreach(_t u8:uint8 u16:uint16 f32:float32)
  string(REPLACE ":" ";" _t ${_t})
  list(GET _t 0 _s)
  list(GET _t 1 _ht)
  daa_halide_library(daa_hl_select_runs_${_s} select select_runs PARAMS response.type=${_ht})
endforeach()
set(_cpu_archives ${DAA_HALIDE_ARCHIVES})
set(_runtimes ${_gen}/daa_halide_runtime.a)
set(_api_defs "")  # DAA_HALIDE_<API>=1 for each GPU API built

# ---------------------------------------------------------------- GPU targets
# The halide-<api> backends: the same generators with their GPU schedule branch, host code
# plain x86-64 (it only launches kernels). One runtime per API besides the CPU one: the
# runtimes define their common part (thread pool, allocator, error handler) as weak symbols,
# and those are the same code in every runtime of one Halide version, so the linker keeps
# one copy; the API parts (halide_opencl_*, halide_vulkan_*, halide_cuda_*) are disjoint.
# (Checked with nm: the only strong symbols are the Vulkan runtime's own allocator classes.)
# Each runtime loads its driver (libOpenCL.so, libvulkan.so, libcuda.so) at first use, so
# libdaa links none of them, and a machine without one reports the backend unsupported.
#   opencl  cl_doubles: K3 centres the window in float64
#   vulkan  vk_int8/vk_int16: u8/u16 frames and maps; vk_float64: K3 as above
#   cuda    cuda_capability_50 (Maxwell; PTX, so newer GPUs and every Jetson JIT it)
# vulkan: Halide 21.0.0's Vulkan allocator cuts regions below the requested size; the
# backend works around it (every allocation a multiple of 64 bytes, README.md: "halide-vulkan").
set(DAA_HALIDE_GPU_APIS opencl cuda vulkan CACHE STRING "GPU APIs of the halide-<api> backends (any of opencl vulkan cuda)")
set(DAA_HALIDE_GPU_TILE 16x8 CACHE STRING "Work-group size XxY of the GPU schedules (kernels/halide_gpu_schedule.h)")
# The host side of a GPU pipeline runs on the library's CPU: arm-64-linux in an aarch64 build
# (a Jetson's halide-cuda), x86-64-linux otherwise.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  set(_gpu_host arm-64-linux)
else()
  set(_gpu_host x86-64-linux)
endif()
set(_gpu_target_opencl ${_gpu_host}-opencl-cl_doubles)
set(_gpu_target_vulkan ${_gpu_host}-vulkan-vk_int8-vk_int16-vk_float64)
set(_gpu_target_cuda ${_gpu_host}-cuda-cuda_capability_50)
string(REPLACE "x" ";" _tile ${DAA_HALIDE_GPU_TILE})
list(GET _tile 0 _tile_x)
list(GET _tile 1 _tile_y)
foreach(api IN LISTS DAA_HALIDE_GPU_APIS)
  if(NOT DEFINED _gpu_target_${api})
    message(FATAL_ERROR "DAA_HALIDE_GPU_APIS: unknown API '${api}' (opencl, vulkan, cuda)")
  endif()
  set(_tg ${_gpu_target_${api}})
  daa_halide_kernel_set(${api}_ "${_tg}" gpu_tile_x=${_tile_x} gpu_tile_y=${_tile_y})
  if(NOT DAA_HALIDE_PREBUILT_DIR)
    add_custom_command(OUTPUT ${_out}/daa_halide_runtime_${api}.a
                       COMMAND daa_morph.generator -r daa_halide_runtime_${api} -o ${_out} -e static_library
                               target=${_tg}-user_context
                       DEPENDS daa_morph.generator COMMENT "Halide: runtime (${_tg})" VERBATIM)
  endif()
  list(APPEND _runtimes ${_gen}/daa_halide_runtime_${api}.a)
  string(TOUPPER ${api} _API)
  list(APPEND _api_defs DAA_HALIDE_${_API}=1)
endforeach()

# One header declaring every generated pipeline (the launchers include it).
set(_decl "// Generated by backends/halide/CMakeLists.txt: every Halide pipeline libdaa links.\n#pragma once\n")
foreach(h IN LISTS DAA_HALIDE_HEADERS)
  string(APPEND _decl "#include \"${h}\"\n")
endforeach()
file(CONFIGURE OUTPUT ${_out}/daa_halide_pipelines.h CONTENT "${_decl}" @ONLY)

add_custom_target(daa_halide_kernels DEPENDS ${DAA_HALIDE_ARCHIVES} ${_runtimes})
daa_add_part(daa_backend_halide
  ${CMAKE_CURRENT_SOURCE_DIR}/halide_backend.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/halide_launchers.cpp)
add_dependencies(daa_backend_halide daa_halide_kernels)
target_include_directories(daa_backend_halide SYSTEM PRIVATE ${_out} ${_gen} ${DAA_HALIDE_ROOT}/include)
target_compile_definitions(daa_backend_halide PRIVATE ${_api_defs})
target_link_libraries(daa_backend_halide PRIVATE ${DAA_HALIDE_ARCHIVES} ${_runtimes} ${CMAKE_DL_LIBS} Threads::Threads)

if(DAA_HALIDE_PREBUILT_DIR)
  return()  # the autoscheduled baselines need the generators
endif()

# ---------------------------------------------------------------- autoscheduled baselines
# The same generators scheduled by the autoschedulers shipped in the wheel (Mullapudi2016,
# Adams2019; Li2018 is aimed at gradient pipelines, Anderson2021 at GPUs), for this machine's target only, and a timing
# program comparing them with the hand schedules. Not part of `all`:
#   cmake --build build --target halide_autoschedule_bench && build/halide_autoschedule_bench
set(_auto_libs "")
set(_auto_target x86-64-linux-avx512_skylake)
function(daa_halide_auto name kernel gen sched)
  set(extra "")
  if(sched STREQUAL "Mullapudi2016")
    set(extra autoscheduler.parallelism=2 autoscheduler.last_level_cache_size=2000000)
  elseif(sched STREQUAL "Adams2019" OR sched STREQUAL "Li2018")
    set(extra autoscheduler.parallelism=2)
  endif()
  daa_halide_library(${name}_${sched} ${kernel} ${gen} TARGETS ${_auto_target} AUTOSCHEDULER ${sched}
                     PARAMS ${ARGN} ${extra})
  set(DAA_HALIDE_ARCHIVES ${DAA_HALIDE_ARCHIVES} PARENT_SCOPE)
  set(_auto_libs ${_auto_libs} ${_out}/${name}_${sched}.a PARENT_SCOPE)
endfunction()
foreach(sched Mullapudi2016 Adams2019)
  daa_halide_auto(daa_hl_auto_morph_u8 morph morph ${sched} input.type=uint8)
  daa_halide_auto(daa_hl_auto_morph_f32 morph morph ${sched} input.type=float32)
  # Mullapudi2016 fails on select with an empty "Error:" (Halide 21.0.0).
  if(NOT sched STREQUAL "Mullapudi2016")
    daa_halide_auto(daa_hl_auto_select_u8 select select ${sched} response.type=uint8)
  endif()
  daa_halide_auto(daa_hl_auto_hs_jacobi_8 horn_schunck hs_iterate ${sched} variant=jacobi fused=8)
  # Adams2019 rejects fit: "Unbounded producer->consumer relationship: repeat_edge -> V"
  # (the window position is data: points(i) + u).
  if(NOT sched STREQUAL "Adams2019")
    daa_halide_auto(daa_hl_auto_fit_u8 fit fit ${sched} frame.type=uint8)
  endif()
endforeach()
add_custom_target(daa_halide_auto_kernels DEPENDS ${_auto_libs})
add_executable(halide_autoschedule_bench EXCLUDE_FROM_ALL
               ${PROJECT_SOURCE_DIR}/bench/halide_autoschedule/halide_autoschedule_bench.cpp)
target_include_directories(halide_autoschedule_bench SYSTEM PRIVATE ${_out} ${DAA_HALIDE_ROOT}/include)
target_link_libraries(halide_autoschedule_bench PRIVATE daa_warnings ${_cpu_archives} ${_auto_libs}
                      ${_out}/daa_halide_runtime.a ${CMAKE_DL_LIBS} Threads::Threads)
add_dependencies(halide_autoschedule_bench daa_halide_kernels daa_halide_auto_kernels)
set_target_properties(halide_autoschedule_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
