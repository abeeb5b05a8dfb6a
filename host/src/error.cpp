#include "daa/error.h"

namespace daa {

const char* to_string(ErrorCategory category) {
  switch (category) {
    case ErrorCategory::invalid_argument:
      return "invalid_argument";
    case ErrorCategory::unsupported:
      return "unsupported";
    case ErrorCategory::device:
      return "device";
    case ErrorCategory::out_of_memory:
      return "out_of_memory";
    case ErrorCategory::io:
      return "io";
  }
  return "unknown";
}

Error::Error(ErrorCategory category, const std::string& message) : std::runtime_error(message), category_(category) {}

}  // namespace daa
