// PLACEHOLDER being replaced.
#include "cli_util.h"
namespace daa::cli {
int cmd_demo(const std::vector<std::string>&) { throw Error(ErrorCategory::unsupported, "not yet built"); }
}  // namespace daa::cli
