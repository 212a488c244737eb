#pragma once

// Tip strategy for part-label masks: the visible rim of the shaft's distal end, where the
// shaft label meets the wrist's (TipSource::kRim).

#include <Eigen/Core>
#include <vector>

#include "endoscale/core/camera.h"
#include "endoscale/geometry/cylinder.h"

namespace endoscale {

// Axial coordinate of the shaft surface point seen along each rim ray (the rim of the shaft's
// end lies on the cylinder's near side, so the first intersection is the rim point).
// `rim_px` are distorted pixels; the result has one entry per rim ray that sees the cylinder
// (AxialCoordinateSeen), in mm along `axis` from axis.point. The tip is their median.
std::vector<double> RimAxialCoordinates(const CylinderAxis& axis, const Camera& camera,
                                        const std::vector<Eigen::Vector2d>& rim_px);

}  // namespace endoscale
