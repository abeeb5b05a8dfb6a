# Writes the SPIR-V words of ${SPV} as `inline constexpr std::array<uint32_t, N> kSpirv_${NAME}`
# into ${HDR} (run by the custom command in CMakeLists.txt; no run-time file lookup).
file(READ ${SPV} hex HEX)
string(LENGTH "${hex}" n)
math(EXPR words "${n} / 8")
# SPIR-V files are little-endian words: bytes b0 b1 b2 b3 -> 0xb3b2b1b0.
set(h "[0-9a-f][0-9a-f]")
string(REGEX REPLACE "(${h})(${h})(${h})(${h})" "0x\\4\\3\\2\\1u," body "${hex}")
string(REGEX REPLACE "((0x[0-9a-f]+u,){8})" "\\1\n" body "${body}")
file(WRITE ${HDR} "// Generated from ${SPV} by embed_spirv.cmake; do not edit.\n#pragma once\n#include <array>\n#include <cstdint>\n"
  "inline constexpr std::array<std::uint32_t, ${words}> kSpirv_${NAME} = {\n${body}};\n")
