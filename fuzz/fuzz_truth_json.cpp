// fuzz/fuzz_truth_json.cpp - read_ground_truth (synth truth.json and data/labels/*.json, what
// `daa eval --truth` and `daa train` read) on arbitrary bytes, then an evaluation of no
// detections against it.
#include <algorithm>

#include "daa/detect.h"
#include "daa/error.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = daa::fuzz::as_file(data, size, "truth.json");
  try {
    const daa::GroundTruth g = daa::read_ground_truth(path);
    std::vector<daa::FrameDetections> none(static_cast<std::size_t>(std::min(g.frames, 64)));
    for (std::size_t k = 0; k < none.size(); ++k) none[k].frame = static_cast<int>(k);
    (void)daa::evaluate(none, g);
  } catch (const daa::Error&) {
  }
  return 0;
}
