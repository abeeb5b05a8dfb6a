#include "backends/opencl/launchers.h"
namespace daa::opencl {
int k4_fuse(FlowVariant) { return 1; }
void launch_horn_schunck(Runtime&, const ClBuffer&, const ClBuffer&, ClBuffer&, ClBuffer&, const detail::FlowArgs&, int,
                         detail::MemoryCounter&) {
  throw Error(ErrorCategory::unsupported, "opencl: K4 not yet built");
}
}  // namespace daa::opencl
