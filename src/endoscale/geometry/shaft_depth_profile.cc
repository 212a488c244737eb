#include "endoscale/geometry/shaft_depth_profile.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"

namespace endoscale {

void ShaftDepthProfileOptions::Check() const {
  if (min_samples_per_half < 1) {
    throw InputError("ShaftDepthProfileOptions", "min_samples_per_half must be >= 1");
  }
}

Expected<ShaftDepthProfile> CompareShaftDepthProfile(const std::vector<ScaleSample>& samples,
                                                     int instrument, DepthSpace space,
                                                     const ShaftDepthProfileOptions& options) {
  options.Check();
  struct LogDepths {
    double pose, network;
  };
  std::vector<LogDepths> points;
  for (const ScaleSample& s : samples) {
    if (s.instrument != instrument || !(s.relative > 0) || !(s.metric_depth_mm > 0)) continue;
    if (!std::isfinite(s.relative) || !std::isfinite(s.metric_depth_mm)) continue;
    const double log_d = std::log(s.relative);
    points.push_back({std::log(s.metric_depth_mm), space == DepthSpace::kDepth ? log_d : -log_d});
  }
  const int half = static_cast<int>(points.size()) / 2;
  if (half < options.min_samples_per_half) {
    return Fail(Status::kInsufficientData,
                "shaft depth profile: " + std::to_string(points.size()) + " samples, " +
                    std::to_string(2 * options.min_samples_per_half) + " needed");
  }
  std::sort(points.begin(), points.end(),
            [](const LogDepths& a, const LogDepths& b) { return a.pose < b.pose; });
  // With an odd count the middle sample belongs to neither half.
  const auto half_medians = [&](size_t begin, size_t end) {
    std::vector<double> pose, network;
    for (size_t i = begin; i < end; ++i) {
      pose.push_back(points[i].pose);
      network.push_back(points[i].network);
    }
    return std::make_pair(Median(pose), Median(network));
  };
  const auto [near_pose, near_network] = half_medians(0, half);
  const auto [far_pose, far_network] = half_medians(points.size() - half, points.size());
  ShaftDepthProfile out;
  out.samples = static_cast<int>(points.size());
  out.pose_log_change = far_pose - near_pose;
  out.network_log_change = far_network - near_network;
  return out;
}

}  // namespace endoscale
