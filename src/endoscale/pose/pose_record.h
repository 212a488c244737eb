#pragma once

#include <map>
#include <nlohmann/json_fwd.hpp>
#include <string>

#include "endoscale/pose/instrument_pose.h"

namespace endoscale {

// The per-frame JSON record of docs/DESIGN.md without "scale" (what `endoscale pose --json`
// writes): {"frame", "status", "reason", "instruments": [{"id", "status", "reason",
// "axis_direction", "axis_point_mm", "tip_mm", "tip_px", "tip_source", "edges_px",
// "quality": {...}}], "timings_ms"}. Lengths in mm, angles in degrees; "edges_px" are the
// undistorted (ideal) pixel lines [a, b, c], a u + b v + c = 0 with a^2 + b^2 = 1 and the
// shaft on the positive side; "tip_mm" / "tip_px" are null when the tip is out of view.
nlohmann::json PoseRecordJson(const std::string& frame, const PoseEstimate& estimate,
                              const std::map<std::string, double>& timings_ms);

}  // namespace endoscale
