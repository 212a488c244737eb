#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>

#include "endoscale/core/camera.h"
#include "endoscale/core/status.h"

namespace endoscale {

// The axis of a cylindrical instrument shaft, in the camera frame (x right, y down, z forward),
// millimetres. `point` is the axis point closest to the camera centre (so point . direction
// = 0); `direction` is a unit vector. Pluecker moment m = point x direction, |m| = d, the
// distance of the camera centre from the axis.
struct CylinderAxis {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();
  double radius_mm = 0;

  // The axis through `any_point` with direction `direction` (normalised here).
  static CylinderAxis Through(const Eigen::Vector3d& any_point, const Eigen::Vector3d& direction,
                              double radius_mm);
  Eigen::Vector3d Moment() const { return point.cross(direction); }
  double Distance() const { return Moment().norm(); }
  // Axial coordinate s of a point: p = point + s * direction + (radial part).
  double AxialCoordinate(const Eigen::Vector3d& p) const { return direction.dot(p - point); }
  // The same axis with the direction reversed.
  CylinderAxis Flipped() const { return {point, -direction, radius_mm}; }
};

// Forward model: the two planes through the camera centre tangent to the cylinder. With
// m_hat = m / d, their unit normals, in normalised image coordinates lines n . (x, y, 1) = 0,
//   n1 = ( sqrt(d^2 - R^2) m_hat + R (a x m_hat) ) / d,
//   n2 = (-sqrt(d^2 - R^2) m_hat + R (a x m_hat) ) / d,
// are signed so that the cylinder lies on their positive side (n_i . P = R for every axis
// point P). Equivalently the paper's l+- = (I +- alpha [a]x) m, alpha = R / sqrt(d^2 - R^2),
// up to scale and sign. Fails (kDegenerate) when the camera is inside or on the cylinder,
// d <= R.
Expected<std::array<Eigen::Vector3d, 2>> EdgeNormalsFromAxis(const CylinderAxis& axis);

// The projected axis line: m as a line in normalised coordinates, m . (x, y, 1) = 0.
Eigen::Vector3d ProjectedAxisLine(const CylinderAxis& axis);

struct AxisFromEdgesOptions {
  // The apparent angular width of the shaft, psi = 2 asin(R / d) = pi - angle(n1, n2). Below
  // this the two planes are too close to tell the distance (a far or thin tool).
  double min_angular_width_rad = 0.2 * 3.14159265358979323846 / 180;
  // |n1 x n2| = sin(psi): the direction is the cross product of two nearly parallel normals.
  void Check() const;
};

// Inverse model (closed form). Given the two tangent-plane normals n1, n2 (any length; each
// signed so that n_i . x_in > 0 for a ray x_in inside the shaft),
//   a  = normalise(n1 x n2),
//   P0 = R (n1 + n2) / (1 + n1 . n2)      (n_i . P0 = R, a . P0 = 0),
// the axis point closest to the camera centre. The sign of `a` is arbitrary here: orient it
// with the tip (CylinderAxis::Flipped). Frame: camera; units: those of `radius_mm`.
// Fails (kDegenerate) when the normals do not enclose a convex region on the positive side
// of both (P0 behind the camera or n1 . n2 >= 1 - eps), or the angular width is below
// options.min_angular_width_rad. Never returns NaN.
Expected<CylinderAxis> AxisFromEdgeNormals(const Eigen::Vector3d& n1, const Eigen::Vector3d& n2,
                                           double radius_mm,
                                           const AxisFromEdgesOptions& options = {});

// Closest point of the axis to the ray t * r (r = (x, y, 1), normalised coordinates): with
// b = a . r, c = r . r, e = r . P0 (P0 . a = 0 for CylinderAxis::point),
//   s = (b e - c (a . P0)) / (c - b^2),   T = P0 + s a.
// Fails (kDegenerate) when the ray is within `min_angle_rad` of parallel to the axis (tool
// pointing at the camera along that ray) or the closest point lies behind the camera.
Expected<Eigen::Vector3d> ClosestAxisPointToRay(const CylinderAxis& axis,
                                                const Eigen::Vector2d& ray_xy,
                                                double min_angle_rad = 1e-3);

// Depth z of the first intersection of the ray t * (x, y, 1) with the (infinite) cylinder:
// with r_perp = r - (r . a) a and P_perp = P - (P . a) a,
//   A t^2 - 2 B t + C = 0,  A = r_perp . r_perp,  B = r_perp . P_perp,  C = |P_perp|^2 - R^2,
//   t = (B - sqrt(B^2 - A C)) / A,  z = t (since r_z = 1).
// Fails (kDegenerate) when the ray misses the cylinder, runs parallel to its axis or meets
// it only behind the camera.
Expected<double> CylinderSurfaceDepth(const CylinderAxis& axis, const Eigen::Vector2d& ray_xy);

// The axial coordinate a ray t * (x, y, 1) sees: where it meets the cylinder, the first surface
// point's (CylinderSurfaceDepth); where it passes just outside (a silhouette pixel, or the
// axis a little off), that of the axis point nearest to it (ClosestAxisPointToRay); nullopt
// when neither exists.
std::optional<double> AxialCoordinateSeen(const CylinderAxis& axis, const Eigen::Vector2d& ray_xy);

// `axis` with its direction pointing away from the distal end, as the image shows it: the image
// of a step along the direction, from the axis point seen at `centroid_px` (distorted pixels of
// the shaft's centroid), must point against `distal_direction_px` (the image direction towards
// the tool's tip). When the step leaves the space in front of the camera, the direction is the
// one pointing towards the camera (z < 0).
CylinderAxis OrientAwayFromTip(const CylinderAxis& axis, const Camera& camera,
                               const Eigen::Vector2d& centroid_px,
                               const Eigen::Vector2d& distal_direction_px);

}  // namespace endoscale
