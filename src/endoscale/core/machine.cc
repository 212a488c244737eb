#include "endoscale/core/machine.h"

#include <fstream>
#include <map>

namespace endoscale {

std::string CpuModelName() {
  // The first processor's block: every core of a machine names the same model.
  std::map<std::string, std::string> fields;
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpuinfo, line) && !line.empty()) {
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    const size_t key_end = line.find_last_not_of(" \t", colon - 1);
    const size_t value = line.find_first_not_of(" \t", colon + 1);
    if (key_end == std::string::npos || value == std::string::npos) continue;
    fields[line.substr(0, key_end + 1)] = line.substr(value);
  }
  const auto name = fields.find("model name");
  if (name == fields.end()) return "unknown CPU";
  // A virtual machine's name is often the vendor's line alone ("AMD EPYC"): its family and
  // model tell the generations apart.
  const auto family = fields.find("cpu family"), model = fields.find("model");
  if (family == fields.end() || model == fields.end()) return name->second;
  return name->second + " (family " + family->second + ", model " + model->second + ")";
}

}  // namespace endoscale
