#pragma once

#include <Eigen/Core>
#include <limits>

namespace endoscale {

// First intersection of a ray from the camera centre, t * r (t > 0), with the solid cylinder of
// radius `radius` around base + s u, s in [0, length] (u unit): the side where
//   |t r_perp - base_perp| = radius,  r_perp = r - (r . u) u,
// and the two end caps. With r = (x, y, 1), t is the depth z. In double precision: the
// renderer's shaft depths are this function's, exactly.
struct CylinderHit {
  double t = std::numeric_limits<double>::infinity();  // infinity: no hit
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();    // outward unit normal at the hit
  bool on_side = false;                                // false: entered through a cap
  bool hit() const { return t < std::numeric_limits<double>::infinity(); }
};
CylinderHit IntersectCappedCylinder(const Eigen::Vector3d& r, const Eigen::Vector3d& base,
                                    const Eigen::Vector3d& u, double length, double radius);

}  // namespace endoscale
