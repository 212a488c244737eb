#pragma once

// The paper's enhancing module: two relative-depth passes, a low-resolution one (close to the
// training size: global structure) and a high-resolution one (detail), fused by a guided filter
// (He et al. 2012): q = a * I + b in every (2r+1)^2 window, with (a, b) the least-squares fit of
// the filtered map p by the guide I, regularised by eps: a = cov(I, p) / (var(I) + eps).

#include <opencv2/core/mat.hpp>

namespace endoscale {

enum class FusionGuide {
  kLowGuidesHigh,  // the paper's choice: the low-resolution map guides, the high one is filtered
  kHighGuidesLow,  // the opposite: the high-resolution map's edges, the low one's levels
};

struct GuidedFusionOptions {
  int radius = 8;     // window radius in output pixels
  double eps = 1e-3;  // regulariser, relative to the guide's mean squared (scale-free)
  FusionGuide guide = FusionGuide::kLowGuidesHigh;
  cv::Size output_size;  // 0 x 0: the high-resolution map's size

  // Throws InputError for radius < 1, eps <= 0 or a negative output size.
  void Check() const;
};

// `map` at `size`, resized bilinearly (itself, not a copy, when it is that size already): how
// both fusion inputs, and a single pass's map, are brought to the output's size.
cv::Mat ResizedBilinear(const cv::Mat& map, cv::Size size);

// Fuses two relative-depth maps of one frame (CV_32F, any sizes; both resized bilinearly to the
// output size). The result is in the filtered map's units (its mean is preserved), so a
// disparity stays a disparity. Uses OpenCV contrib's guidedFilter. Throws InputError for empty
// or non-float maps or maps whose mean is not positive.
cv::Mat FuseMultiResolution(const cv::Mat& low, const cv::Mat& high,
                            const GuidedFusionOptions& options = {});

}  // namespace endoscale
