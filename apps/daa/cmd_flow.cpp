// daa flow [--backend B] [--alpha A] [--iterations N] [--variant jacobi|gauss_seidel|sor]
//          [--omega W] [--multiscale [--levels L] [--warps W] [--presmooth S]]
//          I1 I2 -o OUT.flo [--vis OUT.png]
#include <filesystem>
#include <iostream>
#include <sstream>

#include "cli_util.h"

namespace daa::cli {

namespace {

// The shared parser knows only --name options: turn the short "-o X" / "-oX" into "--o X".
std::vector<std::string> expand_short_output(const std::vector<std::string>& argv) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a == "-o") {
      if (i + 1 >= argv.size()) throw UsageError("option -o needs a value (the output .flo file)");
      out.push_back("--o");
      out.push_back(argv[++i]);
    } else if (a.size() > 2 && a.compare(0, 2, "-o") == 0) {
      out.push_back("--o");
      out.push_back(a.substr(2));
    } else {
      out.push_back(a);
    }
  }
  return out;
}

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string usage() {
  const FlowParams d;
  const PyramidFlowParams m;
  return "usage: daa flow [--backend B] [--alpha A] [--iterations N] [--variant jacobi|gauss_seidel|sor]\n"
         "                [--omega W] [--multiscale [--levels L] [--warps W] [--presmooth S]]\n"
         "                I1 I2 -o OUT.flo [--vis OUT.png]\n\n"
         "K4: Horn-Schunck optical flow from frame I1 to frame I2 (same size and pixel type),\n"
         "written as a Middlebury .flo file (u right, v down, in pixels).\n\n"
         "  --alpha A       smoothness, in f(I) units (intensities in [0, 1]); finite, > 0 (default " +
         fmt(d.alpha) +
         ")\n"
         "  --iterations N  full sweeps, in [0, 100000] (default " +
         std::to_string(d.iterations) +
         ")\n"
         "  --variant V     jacobi, gauss_seidel (four-colour) or sor (default " +
         to_string(d.variant) +
         ")\n"
         "  --omega W       SOR relaxation, in (0, 2), only with --variant sor (default " +
         fmt(d.omega) +
         ")\n"
         "  --multiscale    K5: coarse-to-fine with warping, for motion beyond ~2 px; then --alpha\n"
         "                  defaults to " +
         fmt(m.alpha) + " and --iterations (sweeps per warp) to " + std::to_string(m.iterations) +
         "\n"
         "  --levels L      K5 pyramid levels, in [0, 32], 0 = as many as fit (default " +
         std::to_string(m.levels) +
         ")\n"
         "  --warps W       K5 warps per level, in [1, 100] (default " +
         std::to_string(m.warps) +
         ")\n"
         "  --presmooth S   K5 Gaussian sigma on both frames in px, in [0, 10] (default " +
         fmt(m.presmooth) +
         ")\n"
         "  -o OUT.flo      output flow file (required)\n"
         "  --vis OUT.png   also write a colour-coded picture (Middlebury colour wheel)\n"
         "  --backend B     reference, ..., auto (default auto; DAA_BACKEND sets it)\n";
}

}  // namespace

int cmd_flow(const std::vector<std::string>& argv) {
  const std::string text = usage();
  Args args(expand_short_output(argv),
            {{"backend", true},
             {"alpha", true},
             {"iterations", true},
             {"variant", true},
             {"omega", true},
             {"o", true},
             {"vis", true},
             {"multiscale", false},
             {"levels", true},
             {"warps", true},
             {"presmooth", true}},
            text);
  args.expect_positional(2, "two input frames I1 I2");
  if (!args.has("o")) throw UsageError("-o OUT.flo is required");
  FlowParams p;
  p.alpha = args.number("alpha", p.alpha);
  p.iterations = args.integer("iterations", p.iterations);
  if (args.has("variant")) {
    const std::string name = args.str("variant", "");
    // gauss_seidel_lex is a reference-only comparison scheme, not part of the command.
    if (name != "jacobi" && name != "gauss_seidel" && name != "sor")
      throw UsageError("--variant = '" + name + "' is not one of jacobi, gauss_seidel, sor");
    p.variant = parse_flow_variant(name);
  }
  if (args.has("omega") && p.variant != FlowVariant::sor) throw UsageError("--omega is only used with --variant sor");
  p.omega = args.number("omega", p.omega);
  // Check the parameters before reading anything, so bad usage exits 2 whatever the files.
  if (!(p.alpha > 0.0)) throw UsageError("--alpha = " + args.str("alpha", "") + " must be > 0");
  if (p.iterations < 0 || p.iterations > 100000)
    throw UsageError("--iterations = " + std::to_string(p.iterations) + " is outside [0, 100000]");
  if (p.variant == FlowVariant::sor && !(p.omega > 0.0 && p.omega < 2.0))
    throw UsageError("--omega = " + args.str("omega", "") + " is outside (0, 2)");
  // K5 (--multiscale): its own defaults for alpha and the sweeps per warp.
  const bool multiscale = args.has("multiscale");
  for (const char* k5_only : {"levels", "warps", "presmooth"})
    if (!multiscale && args.has(k5_only))
      throw UsageError(std::string("--") + k5_only + " is only used with --multiscale");
  PyramidFlowParams m;
  if (multiscale) {
    m.alpha = args.number("alpha", m.alpha);
    m.iterations = args.integer("iterations", m.iterations);
    m.variant = p.variant;
    m.omega = p.omega;
    m.levels = args.integer("levels", m.levels);
    m.warps = args.integer("warps", m.warps);
    m.presmooth = args.number("presmooth", m.presmooth);
    if (!(m.alpha > 0.0)) throw UsageError("--alpha = " + args.str("alpha", "") + " must be > 0");
    if (m.levels < 0 || m.levels > 32)
      throw UsageError("--levels = " + std::to_string(m.levels) + " is outside [0, 32]");
    if (m.warps < 1 || m.warps > 100) throw UsageError("--warps = " + std::to_string(m.warps) + " is outside [1, 100]");
    if (!(m.presmooth >= 0.0 && m.presmooth <= 10.0))
      throw UsageError("--presmooth = " + args.str("presmooth", "") + " is outside [0, 10]");
  }
  const std::string out = args.str("o", ""), vis = args.str("vis", "");
  if (out.empty()) throw UsageError("-o needs a file name");
  if (args.has("vis") && vis.empty()) throw UsageError("--vis needs a file name");

  Context ctx = open_context(args);
  const std::string& p1 = args.positional()[0];
  const std::string& p2 = args.positional()[1];
  const HostImage i1 = read_image(p1), i2 = read_image(p2);
  if (i1.width() != i2.width() || i1.height() != i2.height() || i1.type() != i2.type())
    throw UsageError("frames differ: '" + p1 + "' is " + to_string(i1.type()) + " " + std::to_string(i1.width()) + "x" +
                     std::to_string(i1.height()) + ", '" + p2 + "' is " + to_string(i2.type()) + " " +
                     std::to_string(i2.width()) + "x" + std::to_string(i2.height()) +
                     " (both frames must have one size and pixel type)");
  const FlowResult r = multiscale ? ctx.horn_schunck_pyramid(ctx.upload(i1), ctx.upload(i2), m)
                                  : ctx.horn_schunck(ctx.upload(i1), ctx.upload(i2), p);
  const FlowField flow{ctx.download(r.u), ctx.download(r.v)};
  // The picture first: if it fails, no .flo is left behind either.
  if (!vis.empty()) write_flow_png(vis, flow);
  try {
    write_flo(out, flow);
  } catch (...) {
    if (!vis.empty()) std::filesystem::remove(vis);
    throw;
  }
  return 0;
}

}  // namespace daa::cli
