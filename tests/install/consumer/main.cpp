// Opens the reference backend, runs K1 and K2 on a tiny frame with one bright pixel.
#include <daa/daa.h>

#include <cstdio>
#include <vector>

int main() {
  daa::Context ctx = daa::Context::open("reference");
  std::vector<unsigned char> pixels(32 * 16, 50);
  pixels[8 * 32 + 20] = 200;
  const daa::Image frame = ctx.upload(daa::ConstImageView(pixels.data(), daa::PixelType::u8, 32, 16));
  const daa::MorphMaps maps = ctx.morph(frame);
  const auto found = ctx.select(maps.bright, daa::Polarity::bright);
  if (found.size() != 1 || found[0].x != 20 || found[0].y != 8) {
    std::printf("unexpected candidates: %zu\n", found.size());
    return 1;
  }
  std::printf("daa %s: found (%d, %d)\n", daa::version(), found[0].x, found[0].y);
  return 0;
}
