# Cross build for 64-bit ARM Linux (Raspberry Pi 5, Jetson CPU, i.MX 8, ...) with Debian's
# cross toolchain (apt: g++-aarch64-linux-gnu; scripts/bootstrap installs it).
#   cmake -S . -B build-aarch64 -G Ninja --toolchain cmake/toolchains/aarch64-linux-gnu.cmake
# Tests run under qemu user emulation (apt: qemu-user) when it is installed.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(DAA_CROSS_TRIPLE aarch64-linux-gnu)
set(CMAKE_C_COMPILER ${DAA_CROSS_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${DAA_CROSS_TRIPLE}-g++)

# Libraries and headers come from the target's tree only; programs (ninja, the Halide
# generators built for the build host) from the host.
set(CMAKE_FIND_ROOT_PATH /usr/${DAA_CROSS_TRIPLE})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# Header-only packages (Eigen, nlohmann/json) are the build host's: their CMake files are
# arch-independent and Debian's cross compiler searches /usr/include last.
if(NOT DEFINED Eigen3_DIR AND EXISTS /usr/share/eigen3/cmake)
  set(Eigen3_DIR /usr/share/eigen3/cmake)
endif()
if(NOT DEFINED nlohmann_json_DIR AND EXISTS /usr/share/cmake/nlohmann_json)
  set(nlohmann_json_DIR /usr/share/cmake/nlohmann_json)
endif()

# GCC's note that GCC 10 changed how std::pair is passed on AArch64 concerns ABI mixing with
# GCC < 10 objects only, none here.
set(CMAKE_CXX_FLAGS_INIT -Wno-psabi)

# ctest and gtest_discover_tests run the aarch64 binaries through qemu; -L points its
# dynamic loader at the target's libc and libstdc++.
find_program(DAA_QEMU_AARCH64 qemu-aarch64)
if(DAA_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${DAA_QEMU_AARCH64} -L /usr/${DAA_CROSS_TRIPLE})
endif()
