// apps/daa/cli_util.h - argument parsing and output helpers shared by the daa commands.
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

// ---------------------------------------------------------------- corpus runs
// `daa detect` and `daa eval` over a manifest, one shard of it per process (Slurm job array,
// Kubernetes Indexed Job): every input's output is a file named after the input, written
// atomically, and skipped when it exists, so a rerun resumes where a killed one stopped.

/// One manifest line: an input (video, image sequence, synth:...) and, optionally, its
/// ground truth (empty, or "-": a synth: input's own truth).
struct ManifestEntry {
  std::string input;
  std::string truth;
};

/// Reads a manifest: one input per line, optionally followed by a tab (or spaces) and its
/// truth file; blank lines and lines starting with '#' are skipped. daa::Error when the file
/// cannot be read or lists nothing.
std::vector<ManifestEntry> read_manifest(const std::string& path);

/// Shard `index` of `count` (0 <= index < count).
struct Shard {
  int index = 0;
  int count = 1;
};

/// --shard i/n, or --shard n (also /n) with i from $SLURM_ARRAY_TASK_ID (minus
/// $SLURM_ARRAY_TASK_MIN when set) or $JOB_COMPLETION_INDEX; 0/1 without --shard.
/// UsageError naming the option or variable, its value and the allowed range.
Shard parse_shard(const Args& args);

/// The entries of shard s: entry k belongs to shard k % count (manifest order kept).
std::vector<ManifestEntry> entries_of_shard(const std::vector<ManifestEntry>& all, const Shard& s);

/// A file name stem derived from an input: its last path components with every character
/// but [A-Za-z0-9._-] replaced by '_', and a hash of the whole input (distinct inputs get
/// distinct names even when they differ only in replaced characters).
std::string output_stem(const std::string& input);

/// Renames `tmp` to `path` (atomic within a file system); daa::Error naming both on failure.
void commit_file(const std::string& tmp, const std::string& path);

/// A temporary name beside `path` for this process (path + ".tmp<pid>").
std::string temporary_path(const std::string& path);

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
