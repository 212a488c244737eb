#include "endoscale/run/option_names.h"

#include <utility>

namespace endoscale {

std::string RunOptionName(const std::string& field) {
  static const std::pair<const char*, const char*> table[] = {
      {"InstrumentPoseOptions.radius_mm", "radius_mm"},
      {"ScaleTrackerOptions.time_constant_frames", "scale_time_constant"},
      {"ShaftDepthCheckOptions.max_log_disagreement", "max_shaft_disagreement"},
      {"ScaleTrackerOptions.map_log_std", "map_log_std"},
      {"RunOptions.max_depth_mm", "max_depth_mm"},
      {"RunOptions.weights", "weights"},
      {"DepthEstimatorOptions.size", "size"},
      {"DepthEstimatorOptions.fuse_size", "fuse_size"},
      {"RelativeDepthOptions.threads", "threads"},
      {"RelativeDepthOptions.device", "device"},
      {"SegmenterOptions.name", "segmenter"},
      {"SegmenterOptions.head", "head"},
      {"SegmenterOptions.threads", "threads"},
      {"SegmenterOptions.device", "device"},
  };
  for (const auto& [f, name] : table) {
    if (field == f) return name;
  }
  return field;
}

}  // namespace endoscale
