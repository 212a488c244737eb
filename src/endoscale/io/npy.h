#pragma once

// NumPy .npy files (format 1.0 / 2.0), the exchange format with Python tools: float32 arrays
// written C-ordered, little-endian; float32 / float64 arrays read.

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace endoscale {

struct NpyArray {
  std::vector<int64_t> shape;
  std::vector<float> data;  // C order
};

// Writes `data` with `shape` (the product of shape must equal data.size(); InternalError
// otherwise) atomically (a temporary file renamed into place). Throws InputError naming the
// path when it cannot be written.
void WriteNpy(const std::string& path, const std::vector<int64_t>& shape, const float* data);

// Writes a single-channel CV_32F map as an (H, W) array, or a multi-channel one as (C, H, W).
void WriteNpy(const std::string& path, const cv::Mat& map);

// Reads a .npy of float32 ('<f4') or float64 ('<f8', converted) in C order. Throws InputError
// naming the path for a missing file, a bad header, Fortran order, another dtype or a
// truncated body.
NpyArray ReadNpy(const std::string& path);

// The array as a CV_32F H x W map when it is 2-D (or 3-D with a leading 1).
cv::Mat NpyToMat(const NpyArray& array, const std::string& source);

}  // namespace endoscale
