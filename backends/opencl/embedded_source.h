// backends/opencl/embedded_source.h - an OpenCL C file embedded at build time
// (cmake/embed_opencl.cmake): no run-time file lookup.
#pragma once

#include <cstddef>

namespace daa::opencl {

struct EmbeddedSource {
  const char* text;    ///< NUL-terminated OpenCL C
  std::size_t length;  ///< bytes, without the NUL
  const char* hash;    ///< 16 hex digits of its SHA-256 (part of the program cache key)
  const char* name;    ///< path in the source tree, for build logs
};

extern const EmbeddedSource kMorphSource;
extern const EmbeddedSource kSelectSource;
extern const EmbeddedSource kHornSchunckSource;
extern const EmbeddedSource kFitSource;

}  // namespace daa::opencl
