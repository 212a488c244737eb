#pragma once

// What a person looks at: the depth colour-mapped and the instruments drawn on the image.

#include <opencv2/core/mat.hpp>
#include <string>

#include "endoscale/core/camera.h"
#include "endoscale/pose/instrument_pose.h"

namespace endoscale {

// The depth map (CV_32F, mm, 0 unknown) as BGR with OpenCV's TURBO colour map between its 2nd
// and 98th percentiles (near = red, far = blue); unknown pixels are black.
cv::Mat ColorizeDepth(const cv::Mat& depth_mm);

// The image (BGR) with each solved instrument's two edges (green), its axis (yellow) and tip
// (red circle) drawn through the camera's distortion, and `caption` written at the top.
cv::Mat DrawOverlay(const cv::Mat& bgr, const PoseEstimate& poses, const Camera& camera,
                    const std::string& caption);

}  // namespace endoscale
