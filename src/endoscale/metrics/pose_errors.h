#pragma once

#include <Eigen/Core>

namespace endoscale {

// Instrument pose errors as the paper reports them, camera frame, both axis directions
// pointing from the tip back along the shaft:
//   ori_x_deg: error of the rotation about camera X, the angle of the direction in the y-z
//              plane, |wrap(atan2(a_y, a_z) - atan2(g_y, g_z))|;
//   ori_y_deg: the same about camera Y, in the x-z plane with atan2(a_x, a_z);
//   angle_deg: the total angle between the two directions, acos(a . g);
//   tip_abs_mm: |dx|, |dy|, |dz| of the tip positions (mm).
struct PoseErrors {
  double ori_x_deg = 0;
  double ori_y_deg = 0;
  double angle_deg = 0;
  Eigen::Vector3d tip_abs_mm = Eigen::Vector3d::Zero();
};

// Directions need not be unit length (they are normalised); zero vectors are a check failure.
PoseErrors ComputePoseErrors(const Eigen::Vector3d& direction_est,
                             const Eigen::Vector3d& tip_est_mm, const Eigen::Vector3d& direction_gt,
                             const Eigen::Vector3d& tip_gt_mm);

// Angle between two directions, degrees, in [0, 180].
double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

}  // namespace endoscale
