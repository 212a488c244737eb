#include "endoscale/depth/depth_estimator.h"

#include <chrono>
#include <opencv2/imgproc.hpp>
#include <regex>

#include "endoscale/core/errors.h"
#include "endoscale/core/timing.h"

namespace endoscale {

void DepthEstimatorOptions::Check() const {
  CheckNetworkInputSize(size, "DepthEstimatorOptions.size");
  if (fuse_size.area() > 0) CheckNetworkInputSize(fuse_size, "DepthEstimatorOptions.fuse_size");
  if (!(min_depth > 0 && max_depth > min_depth)) {
    throw OptionError("DepthEstimatorOptions.min_depth",
                      "and max_depth: need 0 < min_depth < max_depth");
  }
  fusion.Check();
}

DepthEstimate EstimateRelativeDepth(const RelativeDepthModel& model, const cv::Mat& bgr,
                                    const DepthEstimatorOptions& options) {
  options.Check();
  if (bgr.empty() || bgr.type() != CV_8UC3) throw InputError("image", "must be 8-bit BGR");
  DepthEstimate out;
  const auto start = std::chrono::steady_clock::now();
  const RelativeDepth low = model.Predict({bgr}, options.size).front();
  if (options.fuse_size.area() == 0) {
    out.network_ms = MsSince(start);
    RelativeDepth at_image{ResizedBilinear(low.values, bgr.size()), low.kind};
    out.kind = options.output_kind;
    out.values = options.output_kind == RelativeDepthKind::kDisparity
                     ? ToDisparity(at_image, options.min_depth, options.max_depth)
                     : ToDepth(at_image, options.min_depth, options.max_depth);
    return out;
  }
  const RelativeDepth high = model.Predict({bgr}, options.fuse_size).front();
  out.network_ms = MsSince(start);
  const auto fusion_start = std::chrono::steady_clock::now();
  GuidedFusionOptions fusion = options.fusion;
  fusion.output_size = bgr.size();
  // The low pass at the image's size once: the fusion's input (FuseMultiResolution takes a map
  // already at its output size as it is) and the scale's reference.
  const RelativeDepth low_at_image{
      ResizedBilinear(ToDisparity(low, options.min_depth, options.max_depth), bgr.size()),
      RelativeDepthKind::kDisparity};
  const cv::Mat high_disp = ToDisparity(high, options.min_depth, options.max_depth);
  const RelativeDepth fused{FuseMultiResolution(low_at_image.values, high_disp, fusion),
                            RelativeDepthKind::kDisparity};
  out.fusion_ms = MsSince(fusion_start);
  out.kind = options.output_kind;
  out.values = options.output_kind == RelativeDepthKind::kDisparity
                   ? fused.values
                   : ToDepth(fused, options.min_depth, options.max_depth);
  out.scale_reference = options.output_kind == RelativeDepthKind::kDisparity
                            ? low_at_image.values
                            : ToDepth(low_at_image, options.min_depth, options.max_depth);
  return out;
}

}  // namespace endoscale
