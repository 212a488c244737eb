#include "endoscale/depth/int8_calibration.h"

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"

namespace endoscale {
namespace {

constexpr const char* kFormat = "endoscale-int8-ranges";
constexpr int kVersion = 1;

}  // namespace

Int8Calibration ReadInt8Calibration(const std::string& path) {
  std::ifstream in(path);
  if (!in)
    throw InputError(path, "file not found (make it with `endoscale depth --calibrate-int8`)");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("not JSON: ") + e.what());
  }
  if (!j.is_object() || j.value("format", "") != kFormat) {
    throw InputError(path,
                     std::string("not an int8 range file (\"format\" is not \"") + kFormat + "\")");
  }
  if (j.value("version", 0) != kVersion) {
    throw InputError(path, "version " + j.value("version", nlohmann::json()).dump() +
                               ", this build reads version " + std::to_string(kVersion));
  }
  Int8Calibration c;
  try {
    c.encoder_digest = j.at("encoder_digest").get<std::string>();
    c.images = j.at("images").get<int>();
    c.sizes = j.value("sizes", "");
    c.normalization = j.at("normalization").get<std::string>();
    for (const auto& [name, range] : j.at("ranges").items()) {
      const float lo = range.at(0).get<float>(), hi = range.at(1).get<float>();
      if (!(lo <= hi)) {
        throw InputError(path, "range '" + name + "': smallest " + std::to_string(lo) +
                                   " exceeds largest " + std::to_string(hi));
      }
      c.ranges[name] = {lo, hi};
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("malformed: ") + e.what());
  }
  return c;
}

void WriteInt8Calibration(const std::string& path, const Int8Calibration& c) {
  nlohmann::json ranges = nlohmann::json::object();
  for (const auto& [name, r] : c.ranges) ranges[name] = {r.first, r.second};
  const nlohmann::json j = {
      {"format", kFormat},  {"version", kVersion}, {"encoder_digest", c.encoder_digest},
      {"images", c.images}, {"sizes", c.sizes},    {"normalization", c.normalization},
      {"ranges", ranges}};
  WriteFileAtomic(path, j.dump(1) + "\n");
}

void WidenRange(ActivationRanges& into, const std::string& name, float lo, float hi) {
  const auto it = into.find(name);
  if (it == into.end()) {
    into[name] = {lo, hi};
  } else {
    it->second.first = std::min(it->second.first, lo);
    it->second.second = std::max(it->second.second, hi);
  }
}

}  // namespace endoscale
