#include "endoscale/core/machine.h"

#include <fstream>
#include <map>

namespace endoscale {

namespace {

// /proc/cpuinfo's first processor block, key to value (every core of a machine is the same).
const std::map<std::string, std::string>& FirstProcessorFields() {
  static const std::map<std::string, std::string> fields = [] {
    std::map<std::string, std::string> f;
    std::ifstream cpuinfo("/proc/cpuinfo");
    std::string line;
    while (std::getline(cpuinfo, line) && !line.empty()) {
      const size_t colon = line.find(':');
      if (colon == std::string::npos || colon == 0) continue;
      const size_t key_end = line.find_last_not_of(" \t", colon - 1);
      if (key_end == std::string::npos) continue;
      const size_t value = line.find_first_not_of(" \t", colon + 1);
      f[line.substr(0, key_end + 1)] = value == std::string::npos ? "" : line.substr(value);
    }
    return f;
  }();
  return fields;
}

}  // namespace

std::string CpuInfoField(const std::string& key) {
  const auto it = FirstProcessorFields().find(key);
  return it == FirstProcessorFields().end() ? std::string() : it->second;
}

std::string CpuModelName() {
  const std::string name = CpuInfoField("model name");
  if (name.empty()) return "unknown CPU";
  // A virtual machine's name is often the vendor's line alone ("AMD EPYC"): its family and
  // model tell the generations apart.
  const std::string family = CpuInfoField("cpu family"), model = CpuInfoField("model");
  if (family.empty() || model.empty()) return name;
  return name + " (family " + family + ", model " + model + ")";
}

}  // namespace endoscale
