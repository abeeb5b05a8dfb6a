// fuzz/fuzz_cli_common.h - the daa commands run in the fuzzer's scratch folder on small
// files made there once: a 64x48 scene of two frames (PNG), its truth, a detections file,
// candidates, a .flo, and the default model. Reference backend only.
#pragma once

#include <cstdlib>
#include <iostream>

#include "apps/daa/cli_util.h"
#include "daa/detect.h"
#include "daa/io.h"
#include "daa/synth.h"
#include "fuzz_util.h"

namespace daa::fuzz {

inline void make_cli_files() {
  namespace fs = std::filesystem;
  ::setenv("DAA_BACKEND", "reference", 1);
  ::setenv("DAA_MODEL", (scratch() / "model.json").c_str(), 1);
  fs::current_path(scratch());
  SynthConfig c;
  c.width = 64;
  c.height = 48;
  c.frames = 2;
  c.targets = 2;
  const SynthScene s = synthesize(c);
  write_image("f0.png", s.frames[0].view());
  write_image("f1.png", s.frames[1].view());
  write_truth_json("truth.json", s);
  FlowField flow{HostImage(PixelType::f32, 64, 48), HostImage(PixelType::f32, 64, 48)};
  write_flo("in.flo", flow);
  std::ofstream("c.json") << R"({"candidates": [{"x": 10, "y": 12}, {"x": 63, "y": 47}]})";
  std::ofstream("d.jsonl") << R"({"frame": 0, "detections": []})"
                           << "\n";
  fs::copy_file(DAA_SOURCE_DIR "/models/default.json", "model.json", fs::copy_options::overwrite_existing);
  fs::copy_file(DAA_SOURCE_DIR "/models/default.svm.yml", "default.svm.yml", fs::copy_options::overwrite_existing);
  // The commands' results go to stdout; libFuzzer reports on stderr.
  std::cout.setstate(std::ios::failbit);
}

/// Runs one command; bad usage and daa::Error are the expected outcomes of bad input.
template <typename F>
void run_command(F command, const std::vector<std::string>& argv) {
  try {
    command(argv);
  } catch (const cli::HelpShown&) {
  } catch (const cli::UsageError&) {
  } catch (const Error&) {
  }
}

}  // namespace daa::fuzz
