// daa horizon IN -o MASK.png [--margin M] [--strips N] [--min-contrast C]
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "frame_source.h"

namespace daa::cli {

int cmd_horizon(const std::vector<std::string>& argv) {
  const HorizonParams defaults;
  Args args(expand_short_output(argv), {{"output", true}, {"margin", true}, {"strips", true}, {"min-contrast", true}},
            "usage: daa horizon IN -o MASK.png [--margin M] [--strips N] [--min-contrast C]\n\n"
            "Estimates the horizon of IN (an image, or the first frame of a video, image sequence or\n"
            "synth: scene): per column strip the sky/ground step, then a RANSAC line. Writes the\n"
            "8-bit mask both detectors use (255 sky, 0 ground and M rows above it; default M 0) and\n"
            "prints the line as JSON. N strips (default " +
                std::to_string(defaults.strips) + "), C the step a strip needs in f(I) units (default " +
                std::to_string(defaults.min_contrast) + ").\n");
  args.expect_positional(1, "one input");
  if (!args.has("output")) throw UsageError("-o MASK.png is required");
  HorizonParams p;
  p.strips = args.integer("strips", p.strips);
  p.min_contrast = args.number("min-contrast", p.min_contrast);
  const int margin = args.integer("margin", 0);
  auto source = FrameSource::open(args.positional()[0]);
  HostImage frame;
  if (!source->next(frame)) throw Error(ErrorCategory::io, "'" + args.positional()[0] + "' holds no frame");
  const Horizon h = estimate_horizon(frame, p);
  write_image(args.str("output", ""), horizon_mask(h, frame.width(), frame.height(), margin));
  nlohmann::json j = {{"found", h.found},
                      {"intercept", h.intercept},
                      {"slope", h.slope},
                      {"width", frame.width()},
                      {"height", frame.height()}};
  std::cout << j.dump() << "\n";
  return 0;
}

}  // namespace daa::cli
