// backends/opencl/opencl_backend.h - the OpenCL 1.2 backend's registry row.
#pragma once

#include "backends/backend.h"

namespace daa::opencl {

/// Registry row "opencl": probe lists every OpenCL device (unsupported, with what was found,
/// when there is none); open takes "", "N" (index) or a device-name substring.
detail::BackendEntry registry_entry();

}  // namespace daa::opencl
