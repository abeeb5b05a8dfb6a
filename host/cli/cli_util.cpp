#include "cli_util.h"

#include <unistd.h>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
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

void write_text_file(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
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
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw Error(ErrorCategory::io, "cannot write '" + path + "'");
  }
}

}  // namespace daa::cli
