#pragma once

// Relative depth of one frame as the paper computes it: one network pass, or two passes (low
// and high resolution) fused by the guided filter, returned at the image's size.

#include <opencv2/core/mat.hpp>
#include <string>

#include "endoscale/depth/guided_fusion.h"
#include "endoscale/depth/relative_depth.h"

namespace endoscale {

struct DepthEstimatorOptions {
  cv::Size size{320, 256};  // the (low-resolution) network input
  cv::Size fuse_size;       // the high-resolution pass (the paper: 480x384); 0 x 0 = one pass
  GuidedFusionOptions fusion;
  RelativeDepthKind output_kind = RelativeDepthKind::kDisparity;
  double min_depth = 0.1, max_depth = 100;  // disparity <-> depth (Monodepth2's defaults)

  // Throws InputError naming the option for sizes that are not multiples of 32, a bad depth
  // range or bad fusion options.
  void Check() const;
};

struct DepthEstimate {
  cv::Mat values;  // CV_32F at the image's size
  // With fusion: the low-resolution pass alone, at the image's size and in `kind`; empty
  // without. The map to fit the scale on (run/metric_depth.h TransferScaleToMap): the fused
  // map's tool pixels are biased against its scene by the pass at a size the network was not
  // trained at (docs/results.md, "Where the network is right on the shaft").
  cv::Mat scale_reference;
  RelativeDepthKind kind = RelativeDepthKind::kDisparity;
  double network_ms = 0, fusion_ms = 0;
};

// Runs `model` on a BGR image. With no fusion and `size` equal to the image's size the result
// is the network's raw output (Monodepth2: the scale-0 sigmoid disparity); otherwise it is
// resized bilinearly to the image's size. Fusion works in disparity (what the networks
// predict) and converts afterwards. Throws InputError for an empty or non-BGR image.
DepthEstimate EstimateRelativeDepth(const RelativeDepthModel& model, const cv::Mat& bgr,
                                    const DepthEstimatorOptions& options);

}  // namespace endoscale
