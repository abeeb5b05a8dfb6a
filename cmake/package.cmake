# CPack: a Debian package (dist/daa_<version>_<debarch>.deb) and a relocatable tree
# (dist/daa-<version>-<arch>.tar.gz) of what cmake/install.cmake installs. scripts/package
# runs cpack on the CI build folders (build/, the aarch64 cross build); nothing is rebuilt.
# The tree is relocatable: the tool's RUNPATH is $ORIGIN/../lib (CMakeLists.txt), the .pc and
# CMake files find their prefix from where they lie, the models from the tool's folder.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  set(_daa_deb_arch arm64)
  set(_daa_arch aarch64)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(_daa_deb_arch amd64)
  set(_daa_arch x86_64)
else()
  set(_daa_deb_arch ${CMAKE_SYSTEM_PROCESSOR})
  set(_daa_arch ${CMAKE_SYSTEM_PROCESSOR})
endif()

set(CPACK_GENERATOR "DEB;TGZ")
set(CPACK_PACKAGE_NAME daa)
set(CPACK_PACKAGE_VENDOR "daa-kernels")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_FILE_NAME daa-${PROJECT_VERSION}-${_daa_arch})
set(CPACK_PACKAGE_DIRECTORY ${CMAKE_BINARY_DIR}/cpack)  # scripts/package copies them to dist/
set(CPACK_STRIP_FILES ON)

set(CPACK_DEBIAN_FILE_NAME daa_${PROJECT_VERSION}_${_daa_deb_arch}.deb)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE ${_daa_deb_arch})
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "daa-kernels developers <daa-kernels@localhost>")
set(CPACK_DEBIAN_PACKAGE_SECTION libs)
if(DAA_KERNELS_ONLY)
  set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "Detect-and-avoid image kernels K1-K4 (kernels only: library, headers, CMake and pkg-config files)")
else()
  set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "Detect-and-avoid image kernels K1-K4: library, headers, CMake and pkg-config files, the daa tool and its models")
endif()
if(CMAKE_CROSSCOMPILING)
  # dpkg-shlibdeps knows only this machine's architecture: scripts/package passes the
  # dependencies it reads from the cross-built library (-D CPACK_DEBIAN_PACKAGE_DEPENDS=...).
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS OFF)
else()
  # Debian package names from the libraries the binaries link (dpkg-shlibdeps, apt: dpkg-dev).
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
endif()
# The OpenCL and Vulkan backends find their drivers at run time: suggested, not required.
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "pocl-opencl-icd | opencl-icd, mesa-vulkan-drivers | vulkan-icd")
include(CPack)
