// host/src/context_state.h - what a Context, its images and plans share.
#pragma once

#include <memory>
#include <string>

#include "../../backends/backend.h"

namespace daa::detail {

struct ContextState {
  std::unique_ptr<Backend> backend;
  std::string name;  ///< registry name of the backend
  /// Every call that reaches the device starts here: a lost device refuses them all.
  void check_usable() const {
    if (!backend->usable())
      throw Error(ErrorCategory::device, "context '" + name + "' has lost its device; open a new context");
  }
};

}  // namespace daa::detail
