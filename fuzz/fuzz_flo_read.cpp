// fuzz/fuzz_flo_read.cpp - daa::read_flo (Middlebury .flo) on arbitrary bytes: two f32
// images of the size the header announces, or daa::Error.
#include "daa/error.h"
#include "daa/io.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = daa::fuzz::as_file(data, size, "input.flo");
  try {
    const daa::FlowField f = daa::read_flo(path);
    if (f.u.width() != f.v.width() || f.u.height() != f.v.height() || f.u.type() != daa::PixelType::f32)
      __builtin_trap();
    // The header's size must be backed by the file: 12 bytes + 8 per pixel.
    if (12 + 8 * f.u.size_bytes() / 4 > size) __builtin_trap();
  } catch (const daa::Error&) {
  }
  return 0;
}
