#include "cli_util.h"

#include <unistd.h>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>

namespace daa::cli {

Args::Args(const std::vector<std::string>& argv, const std::map<std::string, bool>& spec, const std::string& usage) {
  for (std::size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << usage;
      throw HelpShown{};
    }
    if (a.size() > 2 && a.compare(0, 2, "--") == 0) {
      std::string name = a.substr(2), value;
      const bool inline_value = name.find('=') != std::string::npos;
      if (inline_value) {
        value = name.substr(name.find('=') + 1);
        name = name.substr(0, name.find('='));
      }
      auto it = spec.find(name);
      if (it == spec.end()) throw UsageError("unknown option --" + name + " (see --help)");
      if (it->second) {
        if (!inline_value) {
          if (i + 1 >= argv.size()) throw UsageError("option --" + name + " needs a value");
          value = argv[++i];
        }
        values_[name].push_back(value);
      } else {
        if (inline_value) throw UsageError("option --" + name + " takes no value");
        values_[name].push_back("");
      }
    } else {
      positional_.push_back(a);
    }
  }
}

std::string Args::str(const std::string& name, const std::string& fallback) const {
  auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second.back();
}

const std::vector<std::string>& Args::all(const std::string& name) const {
  static const std::vector<std::string> none;
  auto it = values_.find(name);
  return it == values_.end() ? none : it->second;
}

int Args::integer(const std::string& name, int fallback) const {
  return has(name) ? parse_int("--" + name, str(name, "")) : fallback;
}

double Args::number(const std::string& name, double fallback) const {
  return has(name) ? parse_double("--" + name, str(name, "")) : fallback;
}

void Args::expect_positional(std::size_t n, const std::string& what) const {
  if (positional_.size() != n)
    throw UsageError("expected " + what + ", got " + std::to_string(positional_.size()) + " positional argument(s)");
}

int parse_int(const std::string& option, const std::string& text) {
  errno = 0;
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno == ERANGE || v < INT32_MIN || v > INT32_MAX)
    throw UsageError(option + " = '" + text + "' is not an integer");
  return static_cast<int>(v);
}

double parse_double(const std::string& option, const std::string& text) {
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v))
    throw UsageError(option + " = '" + text + "' is not a finite number");
  return v;
}

Context open_context(const Args& args) { return Context::open(args.str("backend", "auto")); }

std::string temporary_path(const std::string& path) { return path + ".tmp" + std::to_string(::getpid()); }

void commit_file(const std::string& tmp, const std::string& path) {
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    std::remove(tmp.c_str());
    throw Error(ErrorCategory::io, "cannot rename '" + tmp + "' to '" + path + "': " + std::strerror(e));
  }
}

void write_text_file(const std::string& path, const std::string& text) {
  const std::string tmp = temporary_path(path);
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) throw Error(ErrorCategory::io, "cannot write '" + path + "'");
    f << text;
    f.close();
    if (!f) {
      std::remove(tmp.c_str());
      throw Error(ErrorCategory::io, "writing '" + path + "' failed");
    }
  }
  commit_file(tmp, path);
}

std::vector<ManifestEntry> read_manifest(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(ErrorCategory::io, "cannot open --manifest '" + path + "'");
  std::vector<ManifestEntry> entries;
  std::string line;
  auto trim = [](std::string t) {
    const auto a = t.find_first_not_of(" \t\r"), b = t.find_last_not_of(" \t\r");
    return a == std::string::npos ? std::string() : t.substr(a, b - a + 1);
  };
  while (std::getline(in, line)) {
    line = trim(line);
    if (line.empty() || line[0] == '#') continue;
    ManifestEntry e;
    // A tab separates input and truth; without one, the last run of spaces does (inputs with
    // spaces need the tab).
    auto cut = line.find('\t');
    if (cut == std::string::npos) cut = line.find_last_of(' ');
    e.input = trim(line.substr(0, cut));
    if (cut != std::string::npos) e.truth = trim(line.substr(cut + 1));
    if (e.truth == "-") e.truth.clear();
    entries.push_back(e);
  }
  if (in.bad()) throw Error(ErrorCategory::io, "reading --manifest '" + path + "' failed");
  if (entries.empty()) throw Error(ErrorCategory::io, "--manifest '" + path + "' lists no input");
  return entries;
}

namespace {

// A shard index from the environment of a job array; -1 when none is set.
int shard_index_from_environment(int count, std::string& source) {
  for (const char* var : {"SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"}) {
    const char* v = std::getenv(var);
    if (!v || !*v) continue;
    source = var;
    int index = parse_int(var, v);
    if (source == "SLURM_ARRAY_TASK_ID" && std::getenv("SLURM_ARRAY_TASK_MIN")) {
      index -= parse_int("SLURM_ARRAY_TASK_MIN", std::getenv("SLURM_ARRAY_TASK_MIN"));
      source += " - SLURM_ARRAY_TASK_MIN";
    }
    if (index < 0 || index >= count)
      throw UsageError(source + " = " + std::to_string(index) + " (the shard index of --shard " +
                       std::to_string(count) + ") is outside the allowed range 0.." + std::to_string(count - 1));
    return index;
  }
  return -1;
}

}  // namespace

Shard parse_shard(const Args& args) {
  Shard s;
  if (!args.has("shard")) return s;
  const std::string text = args.str("shard", "");
  const auto slash = text.find('/');
  const std::string index_text = slash == std::string::npos ? "" : text.substr(0, slash);
  const std::string count_text = slash == std::string::npos ? text : text.substr(slash + 1);
  auto bad = [&](const std::string& why) {
    return UsageError("--shard = '" + text + "': " + why + " (expected i/n with n >= 1 and 0 <= i < n, or n alone " +
                      "with i from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX)");
  };
  auto number = [&](const std::string& t, const char* what) {
    errno = 0;
    char* end = nullptr;
    const long v = std::strtol(t.c_str(), &end, 10);
    if (t.empty() || *end != '\0' || errno == ERANGE || v < INT32_MIN || v > INT32_MAX)
      throw bad(std::string(what) + " '" + t + "' is not an integer");
    return static_cast<int>(v);
  };
  s.count = number(count_text, "the shard count");
  if (s.count < 1) throw bad("the shard count " + std::to_string(s.count) + " is outside the allowed range >= 1");
  if (!index_text.empty()) {
    s.index = number(index_text, "the shard index");
    if (s.index < 0 || s.index >= s.count)
      throw bad("the shard index " + std::to_string(s.index) + " is outside the allowed range 0.." +
                std::to_string(s.count - 1));
    return s;
  }
  std::string source;
  s.index = shard_index_from_environment(s.count, source);
  if (s.index < 0) throw bad("no shard index given, and neither SLURM_ARRAY_TASK_ID nor JOB_COMPLETION_INDEX is set");
  return s;
}

std::vector<ManifestEntry> entries_of_shard(const std::vector<ManifestEntry>& all, const Shard& s) {
  std::vector<ManifestEntry> mine;
  for (std::size_t k = 0; k < all.size(); ++k)
    if (static_cast<int>(k % s.count) == s.index) mine.push_back(all[k]);
  return mine;
}

std::string output_stem(const std::string& input) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a 64
  for (unsigned char c : input) h = (h ^ c) * 1099511628211ull;
  // The last two path components say which input it was; the hash keeps names distinct.
  std::string tail = input;
  const auto last = tail.find_last_of('/');
  if (last != std::string::npos && last > 0) {
    const auto before = tail.find_last_of('/', last - 1);
    if (before != std::string::npos) tail = tail.substr(before + 1);
  }
  if (tail.size() > 80) tail = tail.substr(tail.size() - 80);
  for (char& c : tail)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_')) c = '_';
  char hash[17];
  std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(h));
  return tail + "-" + std::string(hash, 8);
}

}  // namespace daa::cli
