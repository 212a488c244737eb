#pragma once

#include <string>

namespace endoscale {

// The CPU this process runs on, as /proc/cpuinfo names it ("AMD EPYC (family 26, model 2)"), for
// the records of timed runs: an absolute time holds only with its hardware named. "unknown
// CPU" where that cannot be read (no /proc, another OS). Never throws.
std::string CpuModelName();

// The value of `key` ("flags", "model name") in /proc/cpuinfo's first processor block, without
// the spaces around it; empty where there is none or the file cannot be read. Never throws.
std::string CpuInfoField(const std::string& key);

}  // namespace endoscale
