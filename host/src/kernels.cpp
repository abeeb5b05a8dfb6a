#include "daa/kernels.h"

#include "daa/error.h"

namespace daa {

const char* to_string(Polarity polarity) { return polarity == Polarity::bright ? "bright" : "dark"; }

const std::array<const char*, kDescriptorSize>& descriptor_names() {
  static const std::array<const char*, kDescriptorSize> names = {
      "b",    "s",    "sigma_x", "sigma_y", "sbr",  "s+min", "s+max", "s-min", "s-max", "s+UL",
      "s+UR", "s+LL", "s+LR",    "s+C",     "s-UL", "s-UR",  "s-LL",  "s-LR",  "s-C"};
  return names;
}

const char* to_string(FlowVariant variant) {
  switch (variant) {
    case FlowVariant::jacobi:
      return "jacobi";
    case FlowVariant::gauss_seidel:
      return "gauss_seidel";
    case FlowVariant::sor:
      return "sor";
    case FlowVariant::gauss_seidel_lex:
      return "gauss_seidel_lex";
  }
  return "unknown";
}

FlowVariant parse_flow_variant(const std::string& name) {
  for (FlowVariant v :
       {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor, FlowVariant::gauss_seidel_lex})
    if (name == to_string(v)) return v;
  throw Error(ErrorCategory::invalid_argument,
              "variant = '" + name + "' is unknown (jacobi, gauss_seidel, sor, gauss_seidel_lex)");
}

}  // namespace daa
