// daa horizon IN -o MASK.png [--margin M] [--strips N] [--min-contrast C] [--skyline-rise F]
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "frame_source.h"

namespace daa::cli {

int cmd_horizon(const std::vector<std::string>& argv) {
  const HorizonParams defaults;
  Args args(expand_short_output(argv),
            {{"output", true}, {"margin", true}, {"strips", true}, {"min-contrast", true}, {"skyline-rise", true}},
            "usage: daa horizon IN -o MASK.png [--margin M] [--strips N] [--min-contrast C] [--skyline-rise F]\n\n"
            "Estimates the horizon of IN (an image, or the first frame of a video, image sequence or\n"
            "synth: scene): per column strip the sky/ground step, then a RANSAC line, raised to the\n"
            "strips' own steps where the ground rises above it by up to F of the height (the skyline;\n"
            "F 0: the line only). Writes the 8-bit mask both detectors use (255 sky, 0 ground and M\n"
            "rows above it; default M 0) and prints the horizon as JSON (skyline: the top ground row\n"
            "per strip, null where the line holds). N strips (default " +
                std::to_string(defaults.strips) + "), C the step a strip needs in f(I) units (default " +
                std::to_string(defaults.min_contrast) + "), F default " + std::to_string(defaults.skyline_rise) +
                ".\n");
  args.expect_positional(1, "one input");
  if (!args.has("output")) throw UsageError("-o MASK.png is required");
  HorizonParams p;
  p.strips = args.integer("strips", p.strips);
  p.min_contrast = args.number("min-contrast", p.min_contrast);
  p.skyline_rise = args.number("skyline-rise", p.skyline_rise);
  const int margin = args.integer("margin", 0);
  auto source = FrameSource::open(args.positional()[0]);
  HostImage frame;
  if (!source->next(frame)) throw Error(ErrorCategory::io, "'" + args.positional()[0] + "' holds no frame");
  const Horizon h = estimate_horizon(frame, p);
  write_image(args.str("output", ""), horizon_mask(h, frame.width(), frame.height(), margin));
  nlohmann::json skyline = nlohmann::json::array();
  for (const double row : h.skyline) skyline.push_back(std::isnan(row) ? nlohmann::json(nullptr) : nlohmann::json(row));
  nlohmann::json j = {{"found", h.found},         {"intercept", h.intercept}, {"slope", h.slope},
                      {"line_fits", h.line_fits}, {"skyline", skyline},       {"width", frame.width()},
                      {"height", frame.height()}};
  std::cout << j.dump() << "\n";
  return 0;
}

}  // namespace daa::cli
