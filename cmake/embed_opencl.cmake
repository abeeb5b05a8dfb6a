# cmake/embed_opencl.cmake - embeds OpenCL C sources into the binary at build time.
#
#   daa_embed_opencl(<target> <symbol> <file.cl>)
# generates ${CMAKE_BINARY_DIR}/embedded/<symbol>.cpp defining
#   extern const daa::opencl::EmbeddedSource <symbol>;   // {text, length, hash}
# (struct in backends/opencl/embedded_source.h) and adds it to <target>. The .cl stays a
# standalone OpenCL C file; nothing is looked up at run time. The hash is the first 16 hex
# digits of the source's SHA-256, part of the program cache key.
#
# Invoked as a script (cmake -DIN=.. -DOUT=.. -DSYMBOL=.. -P embed_opencl.cmake) it writes
# the generated file; the function wires that up as a custom command so edits rebuild it.

if(CMAKE_SCRIPT_MODE_FILE)
  file(READ "${IN}" hex HEX)
  file(SHA256 "${IN}" sha)
  string(SUBSTRING "${sha}" 0 16 hash)
  string(LENGTH "${hex}" hexlen)
  math(EXPR length "${hexlen} / 2")
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
  string(REGEX REPLACE "(0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,)" "\\1\n" bytes "${bytes}")
  file(WRITE "${OUT}.tmp"
"// Generated from ${IN} by cmake/embed_opencl.cmake; do not edit.
#include \"backends/opencl/embedded_source.h\"
namespace daa::opencl {
namespace {
const char text_[] = {
${bytes}0x00};
}  // namespace
extern const EmbeddedSource ${SYMBOL};
const EmbeddedSource ${SYMBOL} = {text_, ${length}u, \"${hash}\", \"${NAME}\"};
}  // namespace daa::opencl
")
  file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
  file(REMOVE "${OUT}.tmp")
  return()
endif()

set(DAA_EMBED_OPENCL_SCRIPT ${CMAKE_CURRENT_LIST_FILE})

function(daa_embed_opencl target symbol file)
  get_filename_component(abs ${file} ABSOLUTE)
  file(RELATIVE_PATH rel ${CMAKE_SOURCE_DIR} ${abs})
  set(out ${CMAKE_BINARY_DIR}/embedded/${symbol}.cpp)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${abs} -DOUT=${out} -DSYMBOL=${symbol} -DNAME=${rel} -P ${DAA_EMBED_OPENCL_SCRIPT}
    DEPENDS ${abs} ${DAA_EMBED_OPENCL_SCRIPT}
    COMMENT "Embedding OpenCL C ${rel}"
    VERBATIM)
  target_sources(${target} PRIVATE ${out})
  # A custom command only runs for targets of its own directory: a custom target here makes
  # <target> (possibly defined elsewhere) wait for the generated file.
  add_custom_target(${target}_embed_${symbol} DEPENDS ${out})
  add_dependencies(${target} ${target}_embed_${symbol})
endfunction()
