#pragma once

// The silhouette check: does a solved pose's cylinder cover its own shaft in the mask
// (InstrumentPoseOptions::min_silhouette_fill refuses it when not).

#include <opencv2/core/mat.hpp>
#include <optional>

#include "endoscale/core/camera.h"
#include "endoscale/pose/instrument_pose.h"

namespace endoscale {

// The fraction of the pixels where the ray meets `pose`'s cylinder behind the tip (the whole
// visible cylinder without a tip), sampled every `stride_px` over the image, that are tool
// pixels (non-zero) of `tool_mask` (CV_8U, the camera's size). With a non-empty `seen` (CV_8U,
// the camera's size), pixels where it is 0 (outside a lens's field stop: nothing is seen there,
// the shaft included) are not counted. Nullopt when the cylinder's image has no sample at all.
// A correct pose covers its own shaft: about 1, less a margin of pixels at the silhouette; a
// wrong one covers tissue too.
std::optional<double> SilhouetteFill(const InstrumentPose& pose, const Camera& camera,
                                     const cv::Mat& tool_mask, int stride_px = 3,
                                     const cv::Mat& seen = cv::Mat());

}  // namespace endoscale
