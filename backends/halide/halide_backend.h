// backends/halide/halide_backend.h - the Halide AOT backends: registry rows, and the few
// internals the tests reach (the error handler).
#pragma once

#include <string>
#include <vector>

#include "../backend.h"

namespace daa::halide {

/// The registry rows of every Halide backend built: "halide" (host CPU, AVX-512/AVX2/x86-64
/// chosen at run time, multithreaded), and "halide-opencl", "halide-vulkan", "halide-cuda"
/// (the GPU targets of DAA_HALIDE_GPU_APIS; `unsupported` where their runtime finds no
/// device).
std::vector<detail::BackendEntry> registry_entries();

/// Test hooks (not for callers of the library).
namespace testing {
/// Calls the generated K1 pipeline of `backend` ("halide", "halide-opencl", ...) with an
/// argument its own checks reject (w = 0); the installed error handler must turn that into
/// daa::Error carrying Halide's message.
void call_pipeline_with_bad_argument(const std::string& backend = "halide");
}  // namespace testing

}  // namespace daa::halide
