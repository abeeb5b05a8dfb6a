// fuzz/fuzz_image_decode.cpp - daa::read_image (PNG, TIFF incl. float, PGM/PPM, 8/16-bit) on
// arbitrary bytes: a HostImage that matches its own size and holds no more pixels than its
// file's header announced (the count: JPEG's orientation may swap the sides), or daa::Error.
#include "daa/error.h"
#include "daa/io.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = daa::fuzz::as_file(data, size, "input.img");
  try {
    const daa::HostImage img = daa::read_image(path);
    const daa::ImageInfo info = daa::read_image_info(path);
    // More pixels than the header announced would slip past read_image's size limits.
    if (static_cast<long long>(img.width()) * img.height() > info.width * info.height) __builtin_trap();
    if (img.width() <= 0 || img.height() <= 0) __builtin_trap();  // an image has pixels
    if (img.size_bytes() != static_cast<std::size_t>(img.width()) * img.height() * daa::pixel_size(img.type()))
      __builtin_trap();
    // Read the last byte: a short buffer shows up under ASan here.
    volatile unsigned char last = static_cast<const unsigned char*>(img.data())[img.size_bytes() - 1];
    (void)last;
  } catch (const daa::Error&) {
  }
  return 0;
}
