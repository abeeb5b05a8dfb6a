// fuzz/fuzz_util.h - what every fuzz target shares: the input as a file (the readers take
// paths, as the tool does), and the rule that bad input may only end in a daa::Error or a
// usage error; any other exception escapes to libFuzzer, which reports it as a crash.
#pragma once

#include <unistd.h>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace daa::fuzz {

/// This process's scratch folder (one per fuzzing process; libFuzzer -jobs run several).
/// Removed at exit (libFuzzer ends a timed run with exit()).
inline const std::filesystem::path& scratch() {
  struct Folder {
    std::filesystem::path dir = std::filesystem::temp_directory_path() / ("daa-fuzz-" + std::to_string(::getpid()));
    Folder() { std::filesystem::create_directories(dir); }
    ~Folder() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  };
  static const Folder folder;
  return folder.dir;
}

/// Writes the input to scratch()/NAME and returns the path.
inline std::string as_file(const std::uint8_t* data, std::size_t size, const std::string& name) {
  const std::string path = (scratch() / name).string();
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

}  // namespace daa::fuzz
