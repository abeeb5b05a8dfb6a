// host/src/context_state.h - what a Context, its images and plans share.
#pragma once

#include <memory>
#include <string>

#include "../../backends/backend.h"

namespace daa::detail {

struct ContextState {
  std::unique_ptr<Backend> backend;
  std::string name;  ///< registry name of the backend
};

}  // namespace daa::detail
