#include "endoscale/io/output_folder.h"

#include <filesystem>
#include <fstream>

#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;

// The same file or folder, whether or not both exist yet (a folder about to be made).
bool SamePath(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) return fs::equivalent(a, b, ec);
  return fs::weakly_canonical(a, ec) == fs::weakly_canonical(b, ec);
}

std::string MarkerLine(const std::string& command) { return "endoscale " + command; }

std::string ReadMarker(const fs::path& dir) {
  std::ifstream in(dir / kOutputMarkerName);
  std::string line;
  std::getline(in, line);
  return line;
}

}  // namespace

void PrepareOutputFolder(const std::string& dir, const std::string& command,
                         const std::vector<std::string>& inputs, bool overwrite) {
  ENDOSCALE_CHECK(!command.empty(), "the command that writes the folder is named");
  if (dir.empty()) throw InputError("output folder", "is empty");
  const fs::path out(dir);
  std::error_code ec;
  for (const std::string& input : inputs) {
    if (input.empty()) continue;
    const fs::path in(input);
    const bool is_input_folder = SamePath(out, in);
    const bool holds_input_file = !fs::is_directory(in, ec) &&
                                  SamePath(out, in.parent_path().empty() ? "." : in.parent_path());
    if (is_input_folder || holds_input_file) {
      throw InputError(
          dir, std::string("is ") + (is_input_folder ? "an input folder" : "the folder of input ") +
                   (is_input_folder ? "" : input) +
                   ": its files would be replaced (--overwrite does not allow "
                   "this); write to another folder, e.g. " +
                   (out.filename().empty() ? "out" : out.filename().string()) + "-" + command);
    }
  }
  if (fs::exists(out, ec) && !fs::is_directory(out, ec)) {
    throw InputError(dir, "exists and is not a folder");
  }
  if (fs::is_directory(out, ec) && !fs::is_empty(out, ec)) {
    const std::string marker = ReadMarker(out);
    if (marker != MarkerLine(command) && !overwrite) {
      const std::string who = marker.empty()
                                  ? std::string("files endoscale ") + command + " did not write"
                                  : "the outputs of `" + marker + "`";
      throw InputError(dir, "holds " + who +
                                ", which would be overwritten: give an empty or new folder, or "
                                "--overwrite to write into it anyway");
    }
  }
  fs::create_directories(out, ec);
  if (!fs::is_directory(out)) throw InputError(dir, "cannot create the output folder");
  if (ReadMarker(out) != MarkerLine(command)) {
    WriteFileAtomic((out / kOutputMarkerName).string(), MarkerLine(command) + "\n");
  }
}

void CheckOutputIsNotAnInput(const std::string& output_file,
                             const std::vector<std::string>& inputs) {
  for (const std::string& input : inputs) {
    if (!input.empty() && SamePath(output_file, input)) {
      throw InputError(output_file, "is also an input: it would be replaced; write elsewhere");
    }
  }
}

}  // namespace endoscale
