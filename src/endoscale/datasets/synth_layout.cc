#include "endoscale/datasets/synth_layout.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "endoscale/core/errors.h"

namespace endoscale {

std::string SequenceName(int index) {
  std::ostringstream name;
  name << "seq_" << std::setw(3) << std::setfill('0') << index;
  return name.str();
}

std::string FrameStem(int frame) {
  std::ostringstream stem;
  stem << std::setw(6) << std::setfill('0') << frame;
  return stem.str();
}

std::vector<std::string> ReadSplit(const std::string& dataset_dir, const std::string& split) {
  namespace fs = std::filesystem;
  const fs::path path = fs::path(dataset_dir) / "splits.json";
  std::ifstream in(path);
  if (!in) throw InputError(path.string(), "not found (expected endoscale synth's dataset layout)");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw InputError(path.string(), std::string("not valid JSON: ") + e.what());
  }
  std::vector<std::string> out;
  if (j.contains(split)) {
    for (const auto& s : j[split]) out.push_back(s.get<std::string>());
  }
  return out;
}

std::vector<std::string> SequenceFrameStems(const std::string& sequence_dir) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(sequence_dir)) throw InputError(sequence_dir, "sequence folder not found");
  std::vector<std::string> stems;
  for (const auto& e : fs::directory_iterator(sequence_dir)) {
    const std::string name = e.path().filename().string();
    const bool digits = name.size() == 10 && std::all_of(name.begin(), name.begin() + 6, ::isdigit);
    if (digits && name.substr(6) == ".png") stems.push_back(name.substr(0, 6));  // NNNNNN.png
  }
  std::sort(stems.begin(), stems.end());
  return stems;
}

}  // namespace endoscale
