#include "endoscale/synth/ray_cylinder.h"

#include <algorithm>
#include <cmath>

namespace endoscale {

CylinderHit IntersectCappedCylinder(const Eigen::Vector3d& r, const Eigen::Vector3d& base,
                                    const Eigen::Vector3d& u, double length, double radius) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  CylinderHit hit;
  const Eigen::Vector3d w = -base;  // ray origin relative to base
  const Eigen::Vector3d d_perp = r - r.dot(u) * u;
  const Eigen::Vector3d w_perp = w - w.dot(u) * u;
  const double A = d_perp.squaredNorm();
  const double B = d_perp.dot(w_perp);
  const double C = w_perp.squaredNorm() - radius * radius;
  double t_lo, t_hi;
  if (A < 1e-15) {  // ray parallel to the axis
    if (C > 0) return hit;
    t_lo = -kInf;
    t_hi = kInf;
  } else {
    const double disc = B * B - A * C;
    if (disc < 0) return hit;
    const double sq = std::sqrt(disc);
    t_lo = (-B - sq) / A;
    t_hi = (-B + sq) / A;
  }
  // Axial coordinate along the ray: s(t) = t (r . u) + w . u.
  const double ru = r.dot(u), wu = w.dot(u);
  double s_lo = -kInf, s_hi = kInf;
  if (std::abs(ru) < 1e-15) {
    if (wu < 0 || wu > length) return hit;
  } else {
    const double ta = (0 - wu) / ru, tb = (length - wu) / ru;
    s_lo = std::min(ta, tb);
    s_hi = std::max(ta, tb);
  }
  const double entry = std::max({t_lo, s_lo, 1e-9});
  const double exit = std::min(t_hi, s_hi);
  if (!(entry <= exit) || !std::isfinite(entry)) return hit;
  hit.t = entry;
  hit.on_side = entry == t_lo;
  if (hit.on_side) {
    const Eigen::Vector3d q = entry * r - base;
    hit.normal = (q - q.dot(u) * u).normalized();
  } else {
    hit.normal = ru > 0 ? -u : u;  // the cap the ray enters through faces it
  }
  return hit;
}

}  // namespace endoscale
