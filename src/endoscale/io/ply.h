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

// The undistorted ray (x, y) of every `stride`-th pixel (CV_32FC2, ceil(H / stride) x
// ceil(W / stride)): undistorting is the costly part of a point cloud, and the same for every
// frame of a camera, so a video computes it once.
cv::Mat RayGrid(const Camera& camera, int stride);

// As above, with the rays of RayGrid(camera, stride).
size_t WritePointCloudPly(const std::string& path, const cv::Mat& depth_mm, const cv::Mat& bgr,
                          const cv::Mat& ray_grid, int stride);

}  // namespace endoscale
