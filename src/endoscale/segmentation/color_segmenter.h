#pragma once

// The segmenter that needs no weights: instruments are grey, metallic or black, tissue is red
// and pink. Per pixel, in HSV: an instrument pixel has a low saturation, or is dark without
// being red (a black shaft in shadow); specular highlights (bright and white, on tissue as on
// metal) are left undecided and filled from their surroundings (by the closing, and where it
// cannot reach, by what lies around the highlight). Where the image has a lens's
// field stop (field_stop.h: an unlit border reaching all four corners around a convex lit
// region), what lies outside it is background, and so are unlit pixels reaching it from the
// border (vignetting). A full-frame view has no field stop, and there nothing dark at the
// border is removed: every shaft enters from the border, and a black one is dark. Then the
// paper's morphological clean-up: opening, closing, holes filled, small components removed.

#include <opencv2/core/mat.hpp>

#include "endoscale/perception/field_stop.h"

namespace endoscale {

struct ColorSegmenterOptions {
  double max_saturation = 0.22;     // HSV saturation in [0, 1] below which a pixel is grey
  double dark_value = 0.20;         // darker pixels are tools unless clearly red...
  double dark_min_red_ratio = 1.6;  // ...R / max(G, B) at or above this is dark tissue;
                                    // in (1, 4], used to 1/64
  // With a field stop: darker pixels connected to the border are background.
  double border_value = 0.06;
  double highlight_value = 0.85;       // brighter and...
  double highlight_saturation = 0.25;  // ...less saturated: a specular highlight
  // A highlight the clean-up leaves (one along a shaft to the image border) becomes tool when
  // at least this fraction of the pixels around it is tool; on tissue it stays background.
  double highlight_min_tool_fraction = 0.75;
  int open_radius_px = 2;  // at 640x512; scaled with the image's width
  int close_radius_px = 6;
  // Components whose outline encloses less (holes included), as a fraction of the image's
  // area, are dropped.
  double min_area_fraction = 0.004;
  FieldStopOptions field_stop;  // enabled = false: the view is taken as full-frame
  void Check() const;           // throws InputError naming the field
};

// The instrument mask of a BGR image (CV_8UC3): CV_8U, 255 instrument, 0 background. Throws
// InputError for an empty or non-BGR image.
cv::Mat SegmentInstrumentsByColor(const cv::Mat& bgr, const ColorSegmenterOptions& options = {});

// The same, and the field stop it found on `bgr` with options.field_stop in `field_stop`.
cv::Mat SegmentInstrumentsByColor(const cv::Mat& bgr, const ColorSegmenterOptions& options,
                                  FieldStop& field_stop);

}  // namespace endoscale
