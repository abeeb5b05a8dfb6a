// fuzz/fuzz_model_json.cpp - CascadeModel::load (the stage 2 model `daa detect --model`
// reads) on arbitrary JSON. The scratch folder holds the default model's SVM as
// default.svm.yml, so JSON naming it gets through to the SVM; a loaded model then scores a
// descriptor (standardisation and LUT lookup on whatever the file said).
#include <array>

#include "daa/detect.h"
#include "daa/error.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  std::filesystem::copy_file(DAA_SOURCE_DIR "/models/default.svm.yml", daa::fuzz::scratch() / "default.svm.yml",
                             std::filesystem::copy_options::overwrite_existing);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = daa::fuzz::as_file(data, size, "model.json");
  try {
    const daa::CascadeModel m = daa::CascadeModel::load(path);
    std::array<double, daa::kDescriptorSize> d{};
    for (std::size_t i = 0; i < d.size(); ++i) d[i] = 0.1 * static_cast<double>(i);
    volatile double llr = m.llr(d);
    (void)llr;
  } catch (const daa::Error&) {
  }
  return 0;
}
