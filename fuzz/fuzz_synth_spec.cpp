// fuzz/fuzz_synth_spec.cpp - the `synth:KEY=VALUE,...` input specification (parse_synth_spec,
// as `daa detect`/`train`/`horizon` read it), the scene it plans and, for small scenes, its
// first and last frames.
#include "apps/daa/cli_util.h"
#include "apps/daa/frame_source.h"
#include "daa/error.h"
#include "daa/synth.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string spec = "synth:" + std::string(reinterpret_cast<const char*>(data), size);
  try {
    const daa::SynthConfig c = daa::cli::parse_synth_spec(spec);
    const daa::SynthScene scene = daa::plan_synth(c);
    if (static_cast<long long>(c.width) * c.height <= 1 << 14) {
      const daa::HostImage first = scene.render_frame(0), last = scene.render_frame(c.frames - 1);
      if (first.width() != c.width || last.height() != c.height) __builtin_trap();
    }
  } catch (const daa::Error&) {
  } catch (const daa::cli::UsageError&) {
  }
  return 0;
}
