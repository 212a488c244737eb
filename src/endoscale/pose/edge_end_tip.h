#pragma once

// Tip strategy for binary masks: where the straight silhouette edges stop
// (TipSource::kEdgeEnd).

#include <array>
#include <optional>

#include "endoscale/core/camera.h"
#include "endoscale/geometry/cylinder.h"
#include "endoscale/geometry/line2d.h"
#include "endoscale/perception/shaft_edges.h"

namespace endoscale {

// Where the straight part of a binary mask's silhouette ends, as an axial coordinate. On each
// side the inlier edge points are walked from the proximal end (largest axial coordinate)
// towards the tip, and the run stops at the first gap of more than `max_gap_px` along the
// edge: past it the silhouette (the clevis' bosses, jaws held in line) only touches the line
// now and then. The farther of the two sides' ends is the tip, so that one side cut short (a
// dent in the mask, another tool over the edge) does not pull it back.
// `mask_fits` are the fits of the mask's edge points (their inlier flags index
// edges.points_ideal), which image refinement replaces in edges.fits.
// In mm along `axis` from axis.point; nullopt when neither side has a run of 10 inlier points.
std::optional<double> StraightEdgeEnd(const CylinderAxis& axis, const Camera& camera,
                                      const ShaftEdges& edges,
                                      const std::array<LineFit, 2>& mask_fits, double max_gap_px);

}  // namespace endoscale
