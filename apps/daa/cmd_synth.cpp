// daa synth [OPTIONS] -o OUTDIR: a synthetic sky sequence (frame_0000.png ... or .tif for
// f32) and its ground truth (truth.json). Written into OUTDIR.tmp<pid>, renamed at the end,
// so a failure leaves nothing behind.
#include <unistd.h>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <regex>

#include "cli_util.h"

namespace daa::cli {

namespace {

const char* kSynthUsage =
    "usage: daa synth [OPTIONS] -o OUTDIR\n"
    "\n"
    "Writes a deterministic synthetic sky sequence: OUTDIR/frame_0000.png, ... (TIFF for f32),\n"
    "OUTDIR/truth.json (config, targets, per-frame positions and visibility, dead pixels,\n"
    "camera motion and the true background flow) and, with --masks, mask_0000.png, ...\n"
    "(255 sky, 0 ground: a K2 mask).\n"
    "\n"
    "  --width W            frame width, [1, 65536] (default 4096); W x H at most 16 MP\n"
    "  --height H           frame height, [1, 65536] (default 3000)\n"
    "  --type T             u8, u16 or f32 (default u8)\n"
    "  --seed S             unsigned 64-bit seed (default 1)\n"
    "  --frames N           frames, [1, 100000] (default 1)\n"
    "  --targets K          random aircraft, [0, 1000] (default 6): 2/3 Gaussian blobs, 1/3\n"
    "                       short wings, 2/3 dark, SBR uniform in [1.12, 1.35]\n"
    "  --horizon F          horizon row as a fraction of the height, [0, 10] (default 0.8;\n"
    "                       >= 1: no ground)\n"
    "  --horizon-tilt T     horizon slope in rows per column, [-10, 10] (default 0)\n"
    "  --clouds C           cloud cover, [0, 1] (default 0.5)\n"
    "  --noise N            Gaussian sensor noise sigma in f(I) units, [0, 0.5] (default 0.004)\n"
    "  --dead-pixels D      stuck pixels, [0, 10000] (default 8)\n"
    "  --camera-dx D        background shift per frame in pixels, [-1000, 1000] (default 0)\n"
    "  --camera-dy D        (default 0)\n"
    "  --camera-rotation R  background rotation per frame in radians about the frame centre,\n"
    "                       [-0.5, 0.5] (default 0)\n"
    "  --masks              also write the sky masks\n"
    "  --force              replace OUTDIR if it exists\n"
    "  -o, --out OUTDIR     output folder (required; must not exist unless --force)\n";

std::uint64_t parse_seed(const std::string& text) {
  errno = 0;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
  if (text.empty() || text[0] == '-' || text[0] == '+' || *end != '\0' || errno == ERANGE)
    throw UsageError("--seed = '" + text + "' is not an unsigned 64-bit integer [0, 18446744073709551615]");
  return v;
}

/// The library names config fields ("config.camera_dx = 2000 is outside ..."); the user
/// typed options: say "--camera-dx = 2000 is outside ...".
std::string as_options(const std::string& message) {
  static const std::regex field(R"(config\.([a-z_]+))");
  std::string out;
  auto it = std::sregex_iterator(message.begin(), message.end(), field);
  std::size_t last = 0;
  for (; it != std::sregex_iterator(); ++it) {
    out += message.substr(last, it->position() - last);
    std::string name = (*it)[1].str();
    for (char& ch : name)
      if (ch == '_') ch = '-';
    out += "--" + name;
    last = it->position() + it->length();
  }
  return out + message.substr(last);
}

std::string frame_name(const char* stem, int k, const char* ext) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%04d%s", stem, k, ext);
  return buf;
}

}  // namespace

int cmd_synth(const std::vector<std::string>& argv_in) {
  std::vector<std::string> argv = argv_in;
  for (auto& a : argv)
    if (a == "-o") a = "--out";
  Args args(argv,
            {{"width", true},
             {"height", true},
             {"type", true},
             {"seed", true},
             {"frames", true},
             {"targets", true},
             {"horizon", true},
             {"horizon-tilt", true},
             {"clouds", true},
             {"noise", true},
             {"dead-pixels", true},
             {"camera-dx", true},
             {"camera-dy", true},
             {"camera-rotation", true},
             {"masks", false},
             {"force", false},
             {"out", true}},
            kSynthUsage);
  args.expect_positional(0, "no positional arguments (the output folder is -o OUTDIR)");
  if (!args.has("out") || args.str("out", "").empty()) throw UsageError("-o OUTDIR is required (see --help)");

  SynthConfig c;
  c.width = args.integer("width", c.width);
  c.height = args.integer("height", c.height);
  const std::string type = args.str("type", "u8");
  if (type == "u8")
    c.type = PixelType::u8;
  else if (type == "u16")
    c.type = PixelType::u16;
  else if (type == "f32")
    c.type = PixelType::f32;
  else
    throw UsageError("--type = '" + type + "' is not one of u8, u16, f32");
  if (args.has("seed")) c.seed = parse_seed(args.str("seed", ""));
  c.frames = args.integer("frames", c.frames);
  c.targets = args.integer("targets", c.targets);
  c.horizon = args.number("horizon", c.horizon);
  c.horizon_tilt = args.number("horizon-tilt", c.horizon_tilt);
  c.clouds = args.number("clouds", c.clouds);
  c.noise = args.number("noise", c.noise);
  c.dead_pixels = args.integer("dead-pixels", c.dead_pixels);
  c.camera_dx = args.number("camera-dx", c.camera_dx);
  c.camera_dy = args.number("camera-dy", c.camera_dy);
  c.camera_rotation = args.number("camera-rotation", c.camera_rotation);

  SynthScene scene;
  try {
    scene = plan_synth(c);  // validates before anything touches the disk
  } catch (const Error& e) {
    if (e.category() == ErrorCategory::invalid_argument) throw UsageError(as_options(e.what()));
    throw;
  }

  namespace fs = std::filesystem;
  const fs::path out = args.str("out", "");
  std::error_code ec;
  if (fs::exists(out, ec) && !args.has("force"))
    throw Error(ErrorCategory::io, "-o '" + out.string() + "' already exists (remove it, or pass --force)");
  const fs::path tmp = out.string() + ".tmp" + std::to_string(::getpid());
  fs::remove_all(tmp, ec);
  if (!fs::create_directories(tmp, ec) || ec)
    throw Error(ErrorCategory::io, "cannot create '" + tmp.string() + "': " + ec.message());
  try {
    const char* ext = c.type == PixelType::f32 ? ".tif" : ".png";
    std::vector<std::string> files;
    const bool progress = c.frames > 1 || static_cast<long long>(c.width) * c.height > 4000000;
    const bool tty = ::isatty(2);
    for (int k = 0; k < c.frames; ++k) {
      files.push_back(frame_name("frame", k, ext));
      write_image((tmp / files.back()).string(), scene.render_frame(k));
      if (args.has("masks")) write_image((tmp / frame_name("mask", k, ".png")).string(), scene.sky_mask(k));
      // One line per ~10 % on a log, one rewritten line on a terminal.
      if (progress && (tty || (k + 1) % std::max(1, c.frames / 10) == 0 || k + 1 == c.frames))
        std::cerr << (tty ? "\r" : "") << "daa synth: frame " << k + 1 << "/" << c.frames << (tty ? "" : "\n")
                  << std::flush;
    }
    if (progress && tty) std::cerr << "\n";
    write_truth_json((tmp / "truth.json").string(), scene, files);
    if (fs::exists(out, ec)) fs::remove_all(out);  // --force
    fs::rename(tmp, out);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  std::cout << "wrote " << c.frames << " frame(s) of " << to_string(c.type) << " " << c.width << "x" << c.height
            << " with " << scene.targets.size() << " target(s) to " << out.string() << "\n";
  return 0;
}

}  // namespace daa::cli
