// PLACEHOLDER being replaced by the K4 reference implementation.
#include "reference.h"
namespace daa::reference {
void horn_schunck(ConstImageView, ConstImageView, ImageView, ImageView, const FlowParams&) {
  throw Error(ErrorCategory::unsupported, "K4 reference not yet built");
}
}  // namespace daa::reference
