#pragma once

// The snake_case name of a run option (the Python binding's argument, the ROS node's
// parameter) for the library's OptionError field names, so that a binding's message reads
// "radius_mm: must be > 0" rather than "InstrumentPoseOptions.radius_mm: must be > 0". The one
// table both bindings share; each adds the few names of its own.

#include <string>

namespace endoscale {

// "InstrumentPoseOptions.radius_mm" -> "radius_mm", "SegmenterOptions.name" -> "segmenter", ...;
// a field not in the table is returned as it is.
std::string RunOptionName(const std::string& field);

}  // namespace endoscale
