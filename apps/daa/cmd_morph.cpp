// daa morph [--backend B] [--w 2] IN --bright OUT --dark OUT
#include <iostream>

#include "cli_util.h"

namespace daa::cli {

int cmd_morph(const std::vector<std::string>& argv) {
  Args args(argv, {{"backend", true}, {"w", true}, {"bright", true}, {"dark", true}},
            "usage: daa morph [--backend B] [--w 2] IN --bright OUT --dark OUT\n\n"
            "K1: writes the bright-on-dark top-hat M+ and the dark-on-bright map M- of IN,\n"
            "each in IN's pixel type (PNG for 8/16-bit, TIFF for float). w in [1, 64].\n");
  args.expect_positional(1, "one input image");
  if (!args.has("bright") || !args.has("dark")) throw UsageError("--bright OUT and --dark OUT are required");
  MorphParams p;
  p.w = args.integer("w", p.w);
  Context ctx = open_context(args);
  const HostImage in = read_image(args.positional()[0]);
  const Image dev = ctx.upload(in);
  const MorphMaps maps = ctx.morph(dev, p);
  write_image(args.str("bright", ""), ctx.download(maps.bright));
  write_image(args.str("dark", ""), ctx.download(maps.dark));
  return 0;
}

}  // namespace daa::cli
