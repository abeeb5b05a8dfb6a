// daa fit [--backend B] [--r 7] [--refine M] IN (--at X,Y ... | --candidates FILE.json) [--json]
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli_util.h"

namespace daa::cli {
namespace {

Point parse_point(const std::string& text) {
  const auto comma = text.find(',');
  if (comma == std::string::npos) throw UsageError("--at = '" + text + "' is not X,Y");
  return Point{parse_int("--at x", text.substr(0, comma)), parse_int("--at y", text.substr(comma + 1))};
}

std::vector<Point> read_candidates(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw Error(ErrorCategory::io, "cannot read candidates '" + path + "'");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(f);
  } catch (const std::exception& e) {
    throw Error(ErrorCategory::io, "candidates '" + path + "' is not valid JSON: " + e.what());
  }
  const nlohmann::json& list = j.is_object() && j.contains("candidates") ? j["candidates"] : j;
  if (!list.is_array())
    throw Error(ErrorCategory::io, "candidates '" + path + "' holds no list (expected daa candidates --json output)");
  std::vector<Point> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    if (!list[i].is_object() || !list[i].contains("x") || !list[i].contains("y") || !list[i]["x"].is_number_integer() ||
        !list[i]["y"].is_number_integer())
      throw Error(ErrorCategory::io, "candidates '" + path + "' entry " + std::to_string(i) + " has no integer x, y");
    out.push_back(Point{list[i]["x"].get<int>(), list[i]["y"].get<int>()});
  }
  return out;
}

}  // namespace

int cmd_fit(const std::vector<std::string>& argv) {
  const FitParams defaults;
  Args args(argv,
            {{"backend", true}, {"r", true}, {"refine", true}, {"at", true}, {"candidates", true}, {"json", false}},
            "usage: daa fit [--backend B] [--r 7] [--refine M] IN (--at X,Y ... | --candidates FILE.json) [--json]\n\n"
            "K3: fits a Gaussian to the (2r+1)^2 window at each position (grid search over\n"
            "sigma 0.5..4.0 px, then M Levenberg-Marquardt steps) and prints the 19-value\n"
            "descriptor. r in [1, 32] (default " +
                std::to_string(defaults.r) +
                "), M in [0, 1000] (default 0). FILE.json is the\n"
                "output of 'daa candidates --json' (or a list of {x, y}).\n");
  args.expect_positional(1, "one input image");
  if (args.has("at") == args.has("candidates"))
    throw UsageError("give either --at X,Y (repeatable) or --candidates FILE");
  FitParams p;
  p.r = args.integer("r", p.r);
  p.refine = args.integer("refine", p.refine);
  std::vector<Point> points;
  for (const auto& a : args.all("at")) points.push_back(parse_point(a));
  if (args.has("candidates")) points = read_candidates(args.str("candidates", ""));

  Context ctx = open_context(args);
  const HostImage in = read_image(args.positional()[0]);
  const Image frame = ctx.upload(in);
  const auto fits = ctx.fit(frame, points, p);
  if (args.has("json")) {
    nlohmann::json j;
    j["image"] = args.positional()[0];
    j["backend"] = ctx.backend_name();
    j["descriptor_names"] = descriptor_names();
    j["fits"] = nlohmann::json::array();
    for (const auto& f : fits)
      j["fits"].push_back(
          {{"x", f.x}, {"y", f.y}, {"descriptor", f.descriptor}, {"sse", f.sse}, {"centre", {f.u0, f.v0}}});
    std::cout << j.dump(2) << "\n";
  } else {
    for (const auto& f : fits) {
      std::cout << "x=" << f.x << " y=" << f.y << " centre=(" << f.u0 << "," << f.v0 << ") sse=" << f.sse << "\n ";
      for (int i = 0; i < kDescriptorSize; ++i) std::cout << " " << descriptor_names()[i] << "=" << f.descriptor[i];
      std::cout << "\n";
    }
  }
  return 0;
}

}  // namespace daa::cli
