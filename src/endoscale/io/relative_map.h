#pragma once

#include <opencv2/core/mat.hpp>
#include <string>

namespace endoscale {

// Reads a relative depth (or disparity) map made by any network: a float TIFF (or any image
// OpenCV reads as one channel of 32-bit float), a NumPy .npy (float32 / float64, shape (H, W)
// or (1, H, W)), or a 16-bit PNG (its integer values, unscaled: only ratios matter). Returns
// CV_32F. Throws InputError naming the path for anything else (8-bit images included: too
// coarse for depth).
cv::Mat ReadRelativeMap(const std::string& path);

}  // namespace endoscale
