// PLACEHOLDER being replaced by the synthetic scene generator.
#include "daa/error.h"
#include "daa/synth.h"
namespace daa {
double SynthScene::horizon_row(double) const { return 0; }
void SynthScene::background_flow(double, double, double& u, double& v) const { u = v = 0; }
SynthScene synthesize(const SynthConfig&) { throw Error(ErrorCategory::unsupported, "not yet built"); }
void write_truth_json(const std::string&, const SynthScene&) { throw Error(ErrorCategory::unsupported, "not yet built"); }
}  // namespace daa
