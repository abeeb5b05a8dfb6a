// fuzz/fuzz_candidates_json.cpp - `daa fit --candidates FILE` on arbitrary bytes as FILE: the
// candidates reader and K3 at whatever positions it accepts, on a 64x48 frame.
#include "fuzz_cli_common.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  daa::fuzz::make_cli_files();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = daa::fuzz::as_file(data, size, "fuzz_candidates.json");
  daa::fuzz::run_command(daa::cli::cmd_fit, {"--backend", "reference", "f0.png", "--candidates", path, "--json"});
  return 0;
}
