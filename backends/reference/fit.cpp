// PLACEHOLDER being replaced by the K3 reference implementation.
#include "reference.h"
namespace daa::reference {
Fit fit(ConstImageView, Point, const detail::FitTemplates&) {
  throw Error(ErrorCategory::unsupported, "K3 reference not yet built");
}
}  // namespace daa::reference
