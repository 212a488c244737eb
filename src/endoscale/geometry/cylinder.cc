#include "endoscale/geometry/cylinder.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include "endoscale/core/errors.h"

namespace endoscale {

CylinderAxis CylinderAxis::Through(const Eigen::Vector3d& any_point,
                                   const Eigen::Vector3d& direction, double radius_mm) {
  const double norm = direction.norm();
  ENDOSCALE_CHECK(norm > 0 && std::isfinite(norm), "axis direction must be non-zero");
  const Eigen::Vector3d a = direction / norm;
  return {any_point - a.dot(any_point) * a, a, radius_mm};
}

Expected<std::array<Eigen::Vector3d, 2>> EdgeNormalsFromAxis(const CylinderAxis& axis) {
  const Eigen::Vector3d m = axis.Moment();
  const double d = m.norm();
  const double R = axis.radius_mm;
  if (!(d > R)) {
    return Fail(Status::kDegenerate, "camera centre inside the cylinder (distance " +
                                         std::to_string(d) + " <= radius " + std::to_string(R) +
                                         ")");
  }
  const Eigen::Vector3d m_hat = m / d;
  const Eigen::Vector3d side = axis.direction.cross(m_hat);
  const double h = std::sqrt(d * d - R * R);
  return std::array<Eigen::Vector3d, 2>{(h * m_hat + R * side) / d, (-h * m_hat + R * side) / d};
}

Eigen::Vector3d ProjectedAxisLine(const CylinderAxis& axis) { return axis.Moment(); }

void AxisFromEdgesOptions::Check() const {
  if (!(min_angular_width_rad >= 0 && min_angular_width_rad < M_PI)) {
    throw InputError("AxisFromEdgesOptions", "min_angular_width_rad must be in [0, pi)");
  }
}

Expected<CylinderAxis> AxisFromEdgeNormals(const Eigen::Vector3d& n1_in,
                                           const Eigen::Vector3d& n2_in, double radius_mm,
                                           const AxisFromEdgesOptions& options) {
  options.Check();
  ENDOSCALE_CHECK(radius_mm > 0, "radius must be positive, got " << radius_mm);
  const double l1 = n1_in.norm(), l2 = n2_in.norm();
  if (!(l1 > 0) || !(l2 > 0) || !std::isfinite(l1) || !std::isfinite(l2)) {
    return Fail(Status::kDegenerate, "edge line is not finite or zero");
  }
  const Eigen::Vector3d n1 = n1_in / l1, n2 = n2_in / l2;
  const double cos_phi = std::clamp(n1.dot(n2), -1.0, 1.0);
  // psi = pi - phi is the angle the shaft subtends: sin(psi / 2) = R / d.
  const double angular_width = M_PI - std::acos(cos_phi);
  if (angular_width < options.min_angular_width_rad) {
    return Fail(Status::kDegenerate,
                "edges almost coincide: the shaft subtends " +
                    std::to_string(angular_width * 180 / M_PI) + " deg (minimum " +
                    std::to_string(options.min_angular_width_rad * 180 / M_PI) + ")");
  }
  const Eigen::Vector3d cross = n1.cross(n2);
  const double sin_phi = cross.norm();
  if (!(sin_phi > 1e-12)) return Fail(Status::kDegenerate, "edge planes are parallel");
  if (cos_phi > 1 - 1e-9) {
    return Fail(Status::kDegenerate, "edge planes face the same way: not the two sides of a shaft");
  }
  const Eigen::Vector3d p0 = radius_mm * (n1 + n2) / (1 + cos_phi);
  if (!p0.allFinite()) return Fail(Status::kDegenerate, "axis point is not finite");
  // The closest axis point may lie behind the image plane while the visible shaft is in front
  // (a shaft passing beside the camera); what cannot be is a shaft wholly behind the camera,
  // which the sign convention of the normals already rules out.
  CylinderAxis axis;
  axis.direction = cross / sin_phi;
  axis.point = p0;
  axis.radius_mm = radius_mm;
  return axis;
}

Expected<Eigen::Vector3d> ClosestAxisPointToRay(const CylinderAxis& axis,
                                                const Eigen::Vector2d& ray_xy,
                                                double min_angle_rad) {
  const Eigen::Vector3d r = ray_xy.homogeneous();
  const Eigen::Vector3d& a = axis.direction;
  const Eigen::Vector3d& p0 = axis.point;
  const double b = a.dot(r), c = r.dot(r), e = r.dot(p0);
  const double denom = c - b * b;  // = c sin^2(angle between r and a)
  if (!(denom > c * std::sin(min_angle_rad) * std::sin(min_angle_rad))) {
    return Fail(Status::kDegenerate, "the tip ray runs along the axis (tool points at the camera)");
  }
  const double s = (b * e - c * a.dot(p0)) / denom;
  const Eigen::Vector3d tip = p0 + s * a;
  if (!(tip.z() > 0)) return Fail(Status::kDegenerate, "the tip would lie behind the camera");
  return tip;
}

Expected<double> CylinderSurfaceDepth(const CylinderAxis& axis, const Eigen::Vector2d& ray_xy) {
  const Eigen::Vector3d r = ray_xy.homogeneous();
  const Eigen::Vector3d& a = axis.direction;
  const Eigen::Vector3d r_perp = r - r.dot(a) * a;
  const Eigen::Vector3d p_perp = axis.point - axis.point.dot(a) * a;
  const double A = r_perp.squaredNorm();
  const double B = r_perp.dot(p_perp);
  const double C = p_perp.squaredNorm() - axis.radius_mm * axis.radius_mm;
  if (!(A > 1e-14)) return Fail(Status::kDegenerate, "ray parallel to the cylinder axis");
  const double disc = B * B - A * C;
  if (disc < 0) return Fail(Status::kDegenerate, "ray misses the cylinder");
  const double t = (B - std::sqrt(disc)) / A;
  if (!(t > 0)) return Fail(Status::kDegenerate, "cylinder surface behind the camera");
  return t;
}

std::optional<double> AxialCoordinateSeen(const CylinderAxis& axis, const Eigen::Vector2d& ray_xy) {
  if (const auto depth = CylinderSurfaceDepth(axis, ray_xy)) {
    return axis.AxialCoordinate(*depth * Eigen::Vector3d(ray_xy.x(), ray_xy.y(), 1));
  }
  if (const auto closest = ClosestAxisPointToRay(axis, ray_xy)) {
    return axis.AxialCoordinate(*closest);
  }
  return std::nullopt;
}

CylinderAxis OrientAwayFromTip(const CylinderAxis& axis, const Camera& camera,
                               const Eigen::Vector2d& centroid_px,
                               const Eigen::Vector2d& distal_direction_px) {
  const auto base = ClosestAxisPointToRay(axis, camera.PixelToNormalized(centroid_px));
  const Eigen::Vector3d p = base ? *base : axis.point;
  // A step that stays in front of the camera; its direction in the image is what counts.
  const double step = std::max(0.5, 0.01 * p.z());
  const Eigen::Vector3d q = p + step * axis.direction;
  if (q.z() <= 0 || p.z() <= 0) return axis.direction.z() > 0 ? axis.Flipped() : axis;
  const Eigen::Vector2d image_dir = camera.ProjectToPixel(q) - camera.ProjectToPixel(p);
  return image_dir.dot(distal_direction_px) > 0 ? axis.Flipped() : axis;
}

}  // namespace endoscale
