// PLACEHOLDER being replaced by the .flo reader/writer.
#include "daa/error.h"
#include "daa/io.h"
namespace daa {
FlowField read_flo(const std::string&) { throw Error(ErrorCategory::unsupported, "not yet built"); }
void write_flo(const std::string&, const FlowField&) { throw Error(ErrorCategory::unsupported, "not yet built"); }
void write_flow_png(const std::string&, const FlowField&, double) {
  throw Error(ErrorCategory::unsupported, "not yet built");
}
}  // namespace daa
