#include "endoscale/core/machine.h"

#include <gtest/gtest.h>

#include <fstream>
#include <string>

namespace endoscale {
namespace {

// The first "model name" line's value, read independently of CpuModelName; empty without one.
std::string FirstModelNameLine() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpuinfo, line)) {
    if (line.rfind("model name", 0) != 0) continue;
    const size_t colon = line.find(':');
    return colon == std::string::npos ? "" : line.substr(line.find_first_not_of(" \t", colon + 1));
  }
  return "";
}

TEST(CpuModelName, NamesTheCpuWithItsFamilyAndModel) {
  const std::string name = CpuModelName();
  const std::string expected = FirstModelNameLine();
  if (expected.empty()) {
    EXPECT_EQ(name, "unknown CPU");
    return;
  }
  EXPECT_EQ(name.rfind(expected, 0), 0u) << name;
  // x86's /proc/cpuinfo gives the family and model numbers as well.
#if defined(__x86_64__)
  EXPECT_NE(name.find(" (family "), std::string::npos) << name;
  EXPECT_NE(name.find(", model "), std::string::npos) << name;
#endif
  EXPECT_EQ(name.find('\n'), std::string::npos);
}

TEST(CpuInfoField, GivesTheFirstProcessorsValuesAndNothingForAnUnknownKey) {
  EXPECT_EQ(CpuInfoField("model name"), FirstModelNameLine());
  EXPECT_EQ(CpuInfoField("no such key"), "");
#if defined(__x86_64__)
  if (!FirstModelNameLine().empty()) {
    const std::string flags = CpuInfoField("flags");
    EXPECT_NE((" " + flags + " ").find(" fpu "), std::string::npos) << flags;  // every x86 has it
  }
#endif
}

}  // namespace
}  // namespace endoscale
