#pragma once

// What the fuzz targets share: the fuzzer's bytes written to a file (the parsers' public
// functions take paths, as users give them), and the contract every target checks: a parser
// given any bytes returns or throws InputError, and nothing else (any other exception, a crash,
// a sanitizer report or an allocation beyond libFuzzer's limit is a finding).

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace endoscale::fuzz {

// A scratch folder of this process, made once (in /dev/shm when there is one: no disk I/O).
inline const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path base = std::filesystem::is_directory("/dev/shm")
                                           ? "/dev/shm"
                                           : std::filesystem::temp_directory_path();
    std::filesystem::path d = base / ("endoscale-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

// Writes the bytes to <scratch>/<name> and returns its path.
inline std::string WriteInput(const uint8_t* data, size_t size, const std::string& name) {
  const std::filesystem::path path = ScratchDir() / name;
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path.string();
}

inline bool StartsWith(const uint8_t* data, size_t size, std::string_view prefix) {
  return size >= prefix.size() &&
         std::string_view(reinterpret_cast<const char*>(data), prefix.size()) == prefix;
}

}  // namespace endoscale::fuzz
