// daa/error.h - the one exception type of the library.
#pragma once

#include "daa/export.h"

#include <stdexcept>
#include <string>

namespace daa {

/// What kind of failure an Error reports.
enum class ErrorCategory {
  invalid_argument,  ///< a caller's argument is outside its allowed range
  unsupported,       ///< the backend, device or build cannot do this
  device,            ///< the device failed (build log, lost device, runtime error)
  out_of_memory,     ///< an allocation failed; the context stays usable
  io,                ///< a file could not be read or written
};

/// Name of a category, e.g. "invalid_argument".
DAA_API const char* to_string(ErrorCategory category);

/// Every failure the library reports is a daa::Error. The message names the argument,
/// its value and the allowed range (or the device and its log).
class DAA_API Error : public std::runtime_error {
 public:
  Error(ErrorCategory category, const std::string& message);
  /// The category of the failure.
  ErrorCategory category() const noexcept { return category_; }

 private:
  ErrorCategory category_;
};

}  // namespace daa
