// fuzz/fuzz_cli_args.cpp - every subcommand's argument parsing, by running the command: the
// input is one argument per line, the first line names the command (info, morph,
// candidates, fit, flow, synth, detect, eval, train, horizon; not demo and bench, whose work
// is fixed and long). Arguments run in the scratch folder on its small files.
//
// Skipped inputs: an argument with '/' or ".." (a command may write or replace what it is
// told to), numbers of more than two digits or with an exponent, a synth: input without its
// own frames, width and height, and `synth` without --width and --height (the defaults,
// 640x480x30 and 4096x3000, and a valid 16 MP scene or 100,000 frames are slow, not wrong).
#include <algorithm>
#include <cctype>
#include <functional>
#include <map>
#include <sstream>

#include "fuzz_cli_common.h"

namespace {

bool sandboxed(const std::string& text) {
  if (text.find("..") != std::string::npos || text.find('/') != std::string::npos) return false;
  int digits = 0;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const unsigned char ch = static_cast<unsigned char>(text[i]);
    digits = std::isdigit(ch) ? digits + 1 : 0;
    if (digits > 2) return false;
    if ((ch == 'e' || ch == 'E') && i + 1 < text.size() &&
        (std::isdigit(static_cast<unsigned char>(text[i + 1])) || text[i + 1] == '+'))
      return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  daa::fuzz::make_cli_files();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using Command = std::function<int(const std::vector<std::string>&)>;
  static const std::map<std::string, Command> commands = {
      {"info", daa::cli::cmd_info},      {"morph", daa::cli::cmd_morph}, {"candidates", daa::cli::cmd_candidates},
      {"fit", daa::cli::cmd_fit},        {"flow", daa::cli::cmd_flow},   {"synth", daa::cli::cmd_synth},
      {"detect", daa::cli::cmd_detect},  {"eval", daa::cli::cmd_eval},   {"train", daa::cli::cmd_train},
      {"horizon", daa::cli::cmd_horizon}};
  const std::string text(reinterpret_cast<const char*>(data), size);
  // A command-line argument cannot hold a NUL byte.
  if (!sandboxed(text) || text.find('\0') != std::string::npos) return -1;  // not added to the corpus
  std::vector<std::string> argv;
  std::stringstream lines(text);
  for (std::string line; std::getline(lines, line);) argv.push_back(line);
  if (argv.empty()) return 0;
  bool width = false, height = false;
  for (const std::string& a : argv) {
    if (a.rfind("synth:", 0) == 0 && (a.find("frames=") == std::string::npos || a.find("width=") == std::string::npos ||
                                      a.find("height=") == std::string::npos))
      return -1;
    width = width || a == "--width";
    height = height || a == "--height";
  }
  if (argv.front() == "synth" && !(width && height)) return -1;
  const auto command = commands.find(argv.front());
  if (command == commands.end()) return 0;
  argv.erase(argv.begin());
  daa::fuzz::run_command(command->second, argv);
  return 0;
}
