#pragma once

#include <opencv2/core/mat.hpp>

#include "endoscale/core/camera.h"
#include "endoscale/core/status.h"
#include "endoscale/geometry/line2d.h"

namespace endoscale {

struct EdgeRefineOptions {
  double search_px = 3;       // how far either side of the current line to look
  double min_contrast = 6;    // grey levels between the two sides for a sample to count
  double sample_step_px = 1;  // spacing of the samples along the line
  int iterations = 2;
  LineFitOptions line_fit;  // the robust refit of the refined points
  void Check() const;       // throws InputError naming the field
};

// Moves a shaft edge line onto the image's intensity edge. Along the line (ideal pixels,
// oriented with the shaft on its positive side) a profile is sampled across it in the
// distorted image; around its steepest point, the inside fraction (I_out - I) / (I_out - I_in),
// with the levels 1.25 px either side, is integrated across the window: for an image whose
// pixels integrate their area this is the distance to the edge, exact for a flat-shaded step. The
// refined points are refitted robustly, which rejects samples at specular highlights and where the
// background matches the shaft. `gray` is CV_32F, the image in grey levels. Fails
// (kInsufficientData) when too few samples show contrast; the caller then keeps the mask's line.
Expected<LineFit> RefineEdgeOnImage(const cv::Mat& gray, const Camera& camera,
                                    const LineFit& edge_ideal,
                                    const EdgeRefineOptions& options = {});

}  // namespace endoscale
