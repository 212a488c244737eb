#pragma once

#include <Eigen/Core>

#include "endoscale/core/camera.h"
#include "endoscale/core/status.h"
#include "endoscale/geometry/cylinder.h"
#include "endoscale/geometry/line2d.h"

namespace endoscale {

// How well two fitted edge lines determine the shaft axis: the edge-line covariances of
// LineFit (theta, rho per line, independent between lines) propagated to the axis through
// the Jacobian of the closed-form inverse (AxisFromEdgeNormals), taken by central finite
// differences:  Sigma_axis = J diag(var_theta1, var_rho1, var_theta2, var_rho2) J^T.
struct AxisUncertainty {
  double angular_width_deg = 0;  // angle the shaft subtends at the camera
  double direction_std_deg = 0;  // 1-sigma angle of the direction error (both dofs together)
  Eigen::Vector3d point_std_mm =
      Eigen::Vector3d::Zero();  // per-axis std of the axis point at s_ref
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();  // (a, p(s_ref))
};

// `edge1_ideal`, `edge2_ideal`: the fits in ideal (undistorted) pixel coordinates, each line
// oriented with its positive side inside the shaft; `K` the intrinsics they are ideal for;
// `s_ref_mm` the axial coordinate (from CylinderAxis::point along its direction) at which the
// point uncertainty is reported (the tip's, typically); `reference` orients the perturbed
// solutions' directions.
// Fails (kDegenerate) when a perturbed solution does not exist (the fit is at the edge of
// degeneracy), so that the caller does not report an uncertainty it could not compute.
Expected<AxisUncertainty> PropagateEdgeUncertainty(const LineFit& edge1_ideal,
                                                   const LineFit& edge2_ideal,
                                                   const Eigen::Matrix3d& K,
                                                   const CylinderAxis& reference, double s_ref_mm);

// `u` (at axial coordinate `s_mm`) with the point's position along the axis uncertain by
// `sigma_px` pixels of the projected axis there: sigma_s = sigma_px / |d pixel / d s|, added as
// sigma_s^2 a a^T to the point covariance, and the per-axis stds recomputed. An axis seen
// end-on moves its image little per mm, so its along-axis position is poorly known. Nothing is
// added for sigma_px <= 0 or when the axis at s is not in front of the camera.
void AddAxialPositionUncertainty(AxisUncertainty& u, const CylinderAxis& axis, const Camera& camera,
                                 double s_mm, double sigma_px);
// The same with the along-axis sigma in mm: sigma_mm^2 a a^T added (nothing for sigma_mm <= 0).
void AddAxialPositionUncertaintyMm(AxisUncertainty& u, const CylinderAxis& axis, double sigma_mm);

// Tangent-plane normal (normalised coordinates) of a line in ideal pixels: n = K^T l.
Eigen::Vector3d IdealLineToNormal(const Line2& line_ideal, const Eigen::Matrix3d& K);

}  // namespace endoscale
