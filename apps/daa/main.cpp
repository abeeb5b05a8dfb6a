// apps/daa/main.cpp - the daa command: dispatch, and the exit-code contract
// (0 success, 2 bad usage, 1 failure, one clear line on stderr).
#include <iostream>
#include <string>
#include <vector>

#include "cli_util.h"

namespace {

const char* kUsage =
    "usage: daa COMMAND [OPTIONS]\n"
    "\n"
    "commands:\n"
    "  info        version, backends, devices, why a backend is unavailable\n"
    "  morph       K1 top-hat maps of an image (bright and dark)\n"
    "  candidates  K2 candidate pixels of an image\n"
    "  fit         K3 Gaussian fit and 19-value descriptor at given positions\n"
    "  flow        K4 Horn-Schunck optical flow between two frames\n"
    "  synth       write a synthetic sky sequence with ground truth\n"
    "  demo        the K1 -> K2 -> K3 pipeline on a built-in synthetic 4096x3000 scene\n"
    "  bench       throughput of every kernel on every backend, with peers and the floor\n"
    "  detect      the cascade or the optical-flow detector on a video, sequence or synth:\n"
    "  eval        per-stage TP rate and FP/frame of detections against ground truth, ROC\n"
    "  train       the stage 2 model (SVM + LUT) from labelled sequences (closed loop)\n"
    "  horizon     the horizon mask of a frame\n"
    "\n"
    "Run 'daa COMMAND --help' for a command's options. --backend B picks a backend\n"
    "(reference, ..., auto); DAA_BACKEND sets the default.\n";

}  // namespace

int main(int argc, char** argv) {
  using namespace daa::cli;
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty()) {
    std::cerr << kUsage;
    return 2;
  }
  const std::string command = args.front();
  args.erase(args.begin());
  if (command == "--help" || command == "-h" || command == "help") {
    std::cout << kUsage;
    return 0;
  }
  if (command == "--version") {
    std::cout << "daa " << daa::version() << "\n";
    return 0;
  }
  try {
    if (command == "info") return cmd_info(args);
    if (command == "morph") return cmd_morph(args);
    if (command == "candidates") return cmd_candidates(args);
    if (command == "fit") return cmd_fit(args);
    if (command == "flow") return cmd_flow(args);
    if (command == "synth") return cmd_synth(args);
    if (command == "demo") return cmd_demo(args);
#ifdef DAA_BUILD_BENCH
    if (command == "bench") return cmd_bench(args);
#else
    if (command == "bench") {
      std::cerr << "daa bench: this daa was built without the benchmark harness (-DDAA_BUILD_BENCH=OFF)\n";
      return 1;
    }
#endif
    if (command == "detect") return cmd_detect(args);
    if (command == "eval") return cmd_eval(args);
    if (command == "train") return cmd_train(args);
    if (command == "horizon") return cmd_horizon(args);
    std::cerr << "daa: unknown command '" << command << "' (see daa --help)\n";
    return 2;
  } catch (const HelpShown&) {
    return 0;
  } catch (const UsageError& e) {
    std::cerr << "daa " << command << ": " << e.what() << "\n";
    return 2;
  } catch (const daa::Error& e) {
    std::cerr << "daa " << command << ": " << e.what() << "\n";
    return e.category() == daa::ErrorCategory::invalid_argument ? 2 : 1;
  } catch (const std::exception& e) {
    std::cerr << "daa " << command << ": " << e.what() << "\n";
    return 1;
  }
}
