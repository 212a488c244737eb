#pragma once

// Tip strategy for binary masks with an image: where the shaft's finish gives way to the
// clevis' (TipSource::kFinishChange); and the same profile checking a part-label rim.

#include <opencv2/core/mat.hpp>
#include <optional>

#include "endoscale/core/camera.h"
#include "endoscale/geometry/cylinder.h"

namespace endoscale {

// The shaft's end on a binary mask, from the image. The silhouette's straight part may run on
// past the shaft: the da Vinci clevis keeps the shaft's radius for its first 5 mm. But the shaft
// and the clevis differ in finish (a black coating, bare steel). From the straight edges' end
// back over `search_mm` along the axis, each step of about a pixel is given the median grey of
// 7 points across the visible half of the cylinder. At each split of that profile the step is
// the difference of the medians over `window_mm` on either side; a split is a change of finish
// when its step is at least `min_step_grey` and `min_step_ratio` times the profile's noise from
// one sample to the next (a ramp of light along the metal is not a step). The shaft's end is
// the change nearest the shaft (the largest step within a window of it), not the largest
// change: the clevis may change its own finish by more (docs/results.md, "A change of finish
// may be the collar's").
struct FinishChangeOptions {
  bool enabled = true;
  double search_mm = 20;      // past the clevis, with shaft to compare it with
  double window_mm = 1.5;     // on either side of a split (at least 3 samples)
  double min_step_grey = 12;  // grey levels (0-255)
  double min_step_ratio = 6;
  double min_collar_mm = 1;  // a split closer to the edges' end is no change of finish
  // CheckRimFinish: how far distal of a label rim the image is searched for the shaft's end.
  // 20 mm missed rims put 22 mm short on rendered seed 6 (a highlight taken for the wrist);
  // 40 mm chosen there, checked on seed 7 (docs/results.md).
  double rim_search_mm = 40;
  void Check() const;  // throws InputError naming the field
};

// FinishChangeOptions: the axial coordinate (mm, camera frame, along `axis` from axis.point) of
// the shaft's end, proximal of the straight edges' end `s_edge`, on `gray` (CV_32F, the
// camera's distorted image); nullopt when the image shows no change of finish there, or the
// axis points at the camera.
std::optional<double> FinishChange(const CylinderAxis& axis, const Camera& camera,
                                   const cv::Mat& gray, double s_edge,
                                   const FinishChangeOptions& options);

// A part-label mask's rim (TipSource::kRim) checked on the image. The segmenter puts the shaft /
// wrist boundary where it sees it; where tools cross, or the wrist's label runs onto the shaft,
// that can lie well short of the shaft's end while the image shows the shaft's finish running
// on. Across a true rim the finish changes (coating to steel), unless shaft and wrist share one.
// So the step across the rim is measured as FinishChange measures one (window_mm on either side,
// min_step_grey, min_step_ratio times the profile's noise); when it is no change of finish, the
// first change within rim_search_mm distal of the rim (past min_collar_mm) is where the shaft may
// end instead.
struct RimFinishCheck {
  double step_grey = 0;    // the distal side's median grey minus the shaft side's, at the rim
  bool confirmed = false;  // that step is a change of finish
  // Unconfirmed: the axial coordinate (mm, along axis from axis.point) of the change of finish
  // the image shows distal of the rim; unset when it shows none.
  std::optional<double> distal_change_axial_mm;
};

// RimFinishCheck at the rim's axial coordinate `s_rim` on `gray` (CV_32F, the distorted image);
// nullopt when the image does not show a window of shaft and of wrist around the rim, or the
// axis points at the camera.
std::optional<RimFinishCheck> CheckRimFinish(const CylinderAxis& axis, const Camera& camera,
                                             const cv::Mat& gray, double s_rim,
                                             const FinishChangeOptions& options);

}  // namespace endoscale
