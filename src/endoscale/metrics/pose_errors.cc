#include "endoscale/metrics/pose_errors.h"

#include <Eigen/Geometry>
#include <cmath>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

double WrappedAbsDeg(double radians) {
  const double wrapped = std::remainder(radians, 2 * M_PI);
  return std::abs(wrapped) * 180 / M_PI;
}

}  // namespace

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  ENDOSCALE_CHECK(a.norm() > 0 && b.norm() > 0, "zero direction");
  // atan2 of |a x b| and a . b is accurate at small angles, where acos is not.
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180 / M_PI;
}

PoseErrors ComputePoseErrors(const Eigen::Vector3d& direction_est,
                             const Eigen::Vector3d& tip_est_mm, const Eigen::Vector3d& direction_gt,
                             const Eigen::Vector3d& tip_gt_mm) {
  ENDOSCALE_CHECK(direction_est.norm() > 0 && direction_gt.norm() > 0, "zero direction");
  const Eigen::Vector3d a = direction_est.normalized(), g = direction_gt.normalized();
  PoseErrors e;
  e.ori_x_deg = WrappedAbsDeg(std::atan2(a.y(), a.z()) - std::atan2(g.y(), g.z()));
  e.ori_y_deg = WrappedAbsDeg(std::atan2(a.x(), a.z()) - std::atan2(g.x(), g.z()));
  e.angle_deg = AngleBetweenDeg(a, g);
  e.tip_abs_mm = (tip_est_mm - tip_gt_mm).cwiseAbs();
  return e;
}

}  // namespace endoscale
