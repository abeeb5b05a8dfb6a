# Installs headers, the libraries, the daa tool, a CMake package (find_package(daa) gives
# daa::daa, daa::synth, daa::io, daa::detect) and a pkg-config file per library.
include(CMakePackageConfigHelpers)

install(TARGETS ${DAA_LIBRARIES} EXPORT daaTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(TARGET daa_tool)  # not in DAA_KERNELS_ONLY builds
  install(TARGETS daa_tool RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
if(DAA_KERNELS_ONLY)  # no image files or detectors built: do not install their declarations
  install(DIRECTORY host/include/daa DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          PATTERN "io.h" EXCLUDE PATTERN "detect.h" EXCLUDE)
else()
  install(DIRECTORY host/include/daa DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()
install(EXPORT daaTargets NAMESPACE daa:: FILE daaTargets.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/daa)

configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/daaConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/daaConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/daa)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/daaConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/daaConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/daaConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/daa)

# The .pc file finds its prefix relative to itself, so an install with --prefix works.
file(RELATIVE_PATH DAA_PC_TO_PREFIX "/prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/prefix")
# daa.pc (libdaa), daa-synth.pc, daa-io.pc, daa-detect.pc (each requires daa).
foreach(lib ${DAA_LIBRARIES})
  get_target_property(DAA_PC_LIB ${lib} OUTPUT_NAME)
  get_target_property(_export ${lib} EXPORT_NAME)
  if(_export STREQUAL "daa")
    set(DAA_PC_NAME daa)
    set(DAA_PC_REQUIRES "")
    set(DAA_PC_WHAT "contexts, images and the kernels on every backend")
  else()
    set(DAA_PC_NAME daa-${_export})
    set(DAA_PC_REQUIRES "Requires: daa = ${PROJECT_VERSION}")
    set(DAA_PC_WHAT "daa/${_export}.h")
  endif()
  configure_file(${CMAKE_CURRENT_LIST_DIR}/daa.pc.in ${CMAKE_CURRENT_BINARY_DIR}/${DAA_PC_NAME}.pc @ONLY)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/${DAA_PC_NAME}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endforeach()

# The shipped stage 2 models: the installed `daa detect --method cascade` finds
# share/daa/models/default.json relative to its own executable (cmd_detect.cpp).
if(TARGET daa_tool)
  install(DIRECTORY models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/daa/models FILES_MATCHING PATTERN "*.json"
          PATTERN "*.svm.yml" PATTERN "README.md")
endif()

# Packages (cpack in this build folder; scripts/package).
include(${CMAKE_CURRENT_LIST_DIR}/package.cmake)
