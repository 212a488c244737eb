#pragma once

// Scratch folders and files for the tests, by name, of this process only. Test-only.

#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

namespace endoscale::testing {

// <temp>/<name>_<process id>, made empty, and removed when the test process ends. The process id
// is in the name because the test binaries of two checkouts run at once (CI beside a developer's
// build) and must not write into, or remove, each other's folders; the removal at exit because
// a training test's folder holds checkpoints (tens of MB), and the names are no longer reused.
// A second call with the same name empties the folder again.
inline std::filesystem::path ScratchDir(const std::string& name) {
  struct RemovedAtExit {
    std::vector<std::filesystem::path> dirs;
    ~RemovedAtExit() {
      std::error_code ignored;
      for (const std::filesystem::path& d : dirs) std::filesystem::remove_all(d, ignored);
    }
  };
  static RemovedAtExit made;
  const std::filesystem::path d = std::filesystem::temp_directory_path() /
                                  (name + "_" + std::to_string(static_cast<long>(::getpid())));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  made.dirs.push_back(d);
  return d;
}

// A path `file_name` in a scratch folder of its own (ScratchDir(folder)): no file there yet.
inline std::filesystem::path ScratchFile(const std::string& folder, const std::string& file_name) {
  return ScratchDir(folder) / file_name;
}

// ScratchDir(name) made absent, for tests of what creates a folder (still removed at exit).
inline std::filesystem::path AbsentScratchDir(const std::string& name) {
  const std::filesystem::path d = ScratchDir(name);
  std::filesystem::remove(d);
  return d;
}

}  // namespace endoscale::testing
