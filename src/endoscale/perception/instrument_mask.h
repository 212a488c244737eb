#pragma once

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace endoscale {

enum class MaskKind {
  kPartLabels,  // 0 background, 1 shaft, 2 wrist, 3 jaws
  kBinary,      // tool / not tool only: the shaft is found from the shape
};

// A mask in docs/DESIGN.md's labels: CV_8U, values 0..3 (a binary mask becomes 0 / 1 = "tool").
struct LabelMask {
  cv::Mat labels;
  MaskKind kind = MaskKind::kPartLabels;
};

// Interprets an 8-bit mask as read from a PNG: values within {0, 1, 2, 3} with a 2 or a 3
// are part labels; {0, 255} or {0, 1} alone are binary. A 3-channel mask whose channels are
// equal is taken as one channel. Throws InputError "<source>: ..." for any other content
// (other values, unequal colour channels, a depth other than 8 bits, an empty image).
LabelMask InterpretMask(const cv::Mat& raw, const std::string& source);

// One instrument of a mask: a connected component (8-connected) of tool pixels. Its masks
// cover only `roi`, the component's bounding box grown by a small margin and clipped to the
// image, so that per-instrument work scales with the instrument, not the image: pixel (u, v)
// of `shaft` is pixel (u + roi.x, v + roi.y) of the image.
struct InstrumentMask {
  cv::Mat shaft;  // CV_8U 0/255 over roi: the shaft pixels (all tool pixels for a binary mask)
  cv::Mat tool;   // CV_8U 0/255 over roi: every pixel of the instrument (shaft, wrist, jaws)
  cv::Rect roi;   // where shaft / tool lie in the image (pixels)
  cv::Size image_size;
  MaskKind kind = MaskKind::kPartLabels;
  int shaft_area = 0;
};

// Splits a mask into instruments, largest shaft first, keeping at most `max_instruments`
// whose shaft has at least `min_shaft_area` pixels. Instruments that touch (tips together) are
// one connected region; it is split by its shafts: with part labels by the shaft label's
// components, with a binary mask by the region's thick parts that reach the image border (at
// the lowest distance-transform level that leaves two or more of them), every other pixel
// going to the nearest. Shafts that cross each other stay one region.
enum class BinarySplit {
  kByThickParts,  // as above
  kNone,          // a binary mask's connected regions are the instruments
};
std::vector<InstrumentMask> SplitInstruments(const LabelMask& mask, int min_shaft_area,
                                             int max_instruments,
                                             BinarySplit binary_split = BinarySplit::kByThickParts);

}  // namespace endoscale
