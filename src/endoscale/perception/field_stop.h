#pragma once

// The lens's field stop: the dark frame around the lit image circle of an endoscope. Pixels
// outside it see nothing, so they get no depth (0 in the TIFF, absent from the PLY).

#include <opencv2/core/mat.hpp>
#include <string>

namespace endoscale {

struct FieldStopOptions {
  bool enabled = true;
  int dark_level = 24;  // a pixel whose brightest channel is below this (0-255) is unlit
  // Less unlit area than this fraction of the image, connected to its border: no field stop.
  double min_outside_fraction = 0.01;
  // The lit region's area over its convex hull's: a lens's field stop is convex, dark tissue at
  // the border is not.
  double min_convexity = 0.97;
  void Check() const;  // throws InputError naming the field
};

bool operator==(const FieldStopOptions& a, const FieldStopOptions& b);
inline bool operator!=(const FieldStopOptions& a, const FieldStopOptions& b) { return !(a == b); }

struct FieldStop {
  bool found = false;
  cv::Mat inside;  // CV_8U, 255 where the scene is seen (every pixel when !found)
  double outside_fraction = 0;
  std::string note;  // why no field stop was found, or what was found
};

// Detects the field stop of `bgr` (8-bit, 3 channels): the unlit pixels connected to the image
// border, when they reach all four corners (a circle or a letterbox, not a dark patch of
// tissue at one side) and leave a convex lit region, whose convex hull is then `inside` (dark
// tissue inside the circle stays inside; the hull's outermost pixel ring only where lit). Otherwise
// `found` is false and every pixel is inside. Throws InputError for an image that is not 8-bit BGR.
FieldStop DetectFieldStop(const cv::Mat& bgr, const FieldStopOptions& options = {});

}  // namespace endoscale
