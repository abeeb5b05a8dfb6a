// fuzz/fuzz_detections_jsonl.cpp - read_detections (the JSONL `daa detect` writes and `daa
// eval` reads) on arbitrary bytes; what it reads must write back as lines it reads again.
#include "daa/detect.h"
#include "daa/error.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = daa::fuzz::as_file(data, size, "detections.jsonl");
  try {
    const auto frames = daa::read_detections(path);
    std::string text;
    for (const auto& f : frames) text += daa::detections_json_line(f) + "\n";
    const std::string again =
        daa::fuzz::as_file(reinterpret_cast<const std::uint8_t*>(text.data()), text.size(), "detections2.jsonl");
    if (daa::read_detections(again).size() != frames.size()) __builtin_trap();
  } catch (const daa::Error&) {
  }
  return 0;
}
