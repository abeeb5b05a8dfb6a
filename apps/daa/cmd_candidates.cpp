// daa candidates [--backend B] [--w 2] [--polarity bright|dark|both] [--threshold T]
//                [--radius Q] [--max N] [--mask M] IN [--json]
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli_util.h"

namespace daa::cli {

int cmd_candidates(const std::vector<std::string>& argv) {
  const SelectParams defaults;
  Args args(argv,
            {{"backend", true},
             {"w", true},
             {"polarity", true},
             {"threshold", true},
             {"radius", true},
             {"max", true},
             {"mask", true},
             {"json", false}},
            "usage: daa candidates [--backend B] [--w 2] [--polarity bright|dark|both] [--threshold T]\n"
            "                      [--radius Q] [--max N] [--mask M] IN [--json]\n\n"
            "K1 then K2: local maxima of the top-hat maps above T, suppressed within radius Q,\n"
            "strongest first, at most N per polarity. T is in f(I) units (a fraction of full\n"
            "scale: 255 for 8-bit, 65535 for 16-bit), default " +
                std::to_string(defaults.threshold) + "; Q default " + std::to_string(defaults.radius) + ", N default " +
                std::to_string(defaults.max_count) +
                ". M is an 8-bit image of IN's size; pixels where it is 0 are ignored.\n");
  args.expect_positional(1, "one input image");
  const std::string polarity = args.str("polarity", "both");
  if (polarity != "bright" && polarity != "dark" && polarity != "both")
    throw UsageError("--polarity = '" + polarity + "' is not one of bright, dark, both");
  MorphParams mp;
  mp.w = args.integer("w", mp.w);
  SelectParams sp;
  sp.threshold = args.number("threshold", sp.threshold);
  sp.radius = args.integer("radius", sp.radius);
  sp.max_count = args.integer("max", sp.max_count);

  Context ctx = open_context(args);
  const HostImage in = read_image(args.positional()[0]);
  Image mask;
  if (args.has("mask")) {
    const HostImage m = read_image(args.str("mask", ""));
    if (m.type() != PixelType::u8 || m.width() != in.width() || m.height() != in.height())
      throw Error(ErrorCategory::invalid_argument, "--mask '" + args.str("mask", "") + "' is " + to_string(m.type()) +
                                                       " " + std::to_string(m.width()) + "x" +
                                                       std::to_string(m.height()) + ", must be 8-bit " +
                                                       std::to_string(in.width()) + "x" + std::to_string(in.height()));
    mask = ctx.upload(m);
  }
  const Image frame = ctx.upload(in);
  const MorphMaps maps = ctx.morph(frame, mp);
  std::vector<Candidate> all;
  for (Polarity pol : {Polarity::bright, Polarity::dark}) {
    if (polarity != "both" && polarity != to_string(pol)) continue;
    const auto c =
        ctx.select(pol == Polarity::bright ? maps.bright : maps.dark, pol, sp, mask.valid() ? &mask : nullptr);
    all.insert(all.end(), c.begin(), c.end());
  }
  if (args.has("json")) {
    nlohmann::json j;
    j["image"] = args.positional()[0];
    j["width"] = in.width();
    j["height"] = in.height();
    j["backend"] = ctx.backend_name();
    j["candidates"] = nlohmann::json::array();
    for (const auto& c : all)
      j["candidates"].push_back(
          {{"x", c.x}, {"y", c.y}, {"response", c.response}, {"polarity", to_string(c.polarity)}});
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << all.size() << " candidates (" << ctx.backend_name() << ")\n";
    for (const auto& c : all)
      std::cout << "  " << to_string(c.polarity) << " x=" << c.x << " y=" << c.y << " response=" << c.response << "\n";
  }
  return 0;
}

}  // namespace daa::cli
