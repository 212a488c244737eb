#pragma once

#include <opencv2/core/mat.hpp>
#include <string>

#include "endoscale/core/camera.h"

namespace endoscale {

// Writes the metric depth map as a point cloud: binary little-endian PLY, float x y z (mm,
// camera frame: each pixel's undistorted ray times its depth) and uchar red green blue from
// `bgr` (grey when empty); pixels of depth 0 (unknown) are left out. Every `stride`-th pixel in
// u and v. Atomic. Returns the number of points. Throws InputError for sizes that differ.
size_t WritePointCloudPly(const std::string& path, const cv::Mat& depth_mm, const cv::Mat& bgr,
                          const Camera& camera, int stride = 1);

}  // namespace endoscale
