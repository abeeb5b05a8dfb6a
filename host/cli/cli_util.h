// host/cli/cli_util.h - argument parsing and output helpers shared by the daa commands.
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "daa/daa.h"

namespace daa::cli {

/// Bad usage: the command prints it and exits with status 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Thrown by --help after printing: exit 0.
struct HelpShown {};

/// A command's options: each `--name` takes a value unless declared a flag. Options may be
/// repeated (values collect in order). Everything else is positional.
class Args {
 public:
  /// `spec` maps option names (without --) to true when the option takes a value.
  Args(const std::vector<std::string>& argv, const std::map<std::string, bool>& spec, const std::string& usage);

  bool has(const std::string& name) const { return values_.count(name) != 0; }
  std::string str(const std::string& name, const std::string& fallback) const;
  const std::vector<std::string>& all(const std::string& name) const;
  int integer(const std::string& name, int fallback) const;
  double number(const std::string& name, double fallback) const;
  const std::vector<std::string>& positional() const { return positional_; }
  /// Requires exactly `n` positional arguments, naming what they are.
  void expect_positional(std::size_t n, const std::string& what) const;

 private:
  std::map<std::string, std::vector<std::string>> values_;
  std::vector<std::string> positional_;
};

int parse_int(const std::string& option, const std::string& text);
double parse_double(const std::string& option, const std::string& text);

/// Opens the context named by --backend (default "auto", which honours DAA_BACKEND).
Context open_context(const Args& args);

/// Writes text to `path` completely or not at all (temporary file, then rename).
void write_text_file(const std::string& path, const std::string& text);

/// The commands.
int cmd_info(const std::vector<std::string>& argv);
int cmd_morph(const std::vector<std::string>& argv);
int cmd_candidates(const std::vector<std::string>& argv);
int cmd_fit(const std::vector<std::string>& argv);
int cmd_flow(const std::vector<std::string>& argv);
int cmd_synth(const std::vector<std::string>& argv);
int cmd_demo(const std::vector<std::string>& argv);
int cmd_bench(const std::vector<std::string>& argv);
int cmd_detect(const std::vector<std::string>& argv);
int cmd_eval(const std::vector<std::string>& argv);
int cmd_train(const std::vector<std::string>& argv);
int cmd_horizon(const std::vector<std::string>& argv);

}  // namespace daa::cli
