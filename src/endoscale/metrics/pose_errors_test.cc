#include "endoscale/metrics/pose_errors.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

namespace endoscale {
namespace {

TEST(PoseErrors, RotationAboutCameraXShowsInOriXOnly) {
  const Eigen::Vector3d truth = Eigen::Vector3d(0.3, 0.4, -0.8).normalized();
  const Eigen::Vector3d in_yz = Eigen::AngleAxisd(2 * M_PI / 180, Eigen::Vector3d::UnitX()) *
                                Eigen::Vector3d(0, 0.4, -0.8).normalized();
  // A direction in the y-z plane rotated about X keeps a_x = 0: only Ori X changes.
  const auto e = ComputePoseErrors(in_yz, {1, 2, 3}, Eigen::Vector3d(0, 0.4, -0.8), {1.5, 1, 3});
  EXPECT_NEAR(e.ori_x_deg, 2, 1e-9);
  EXPECT_NEAR(e.ori_y_deg, 0, 1e-9);
  EXPECT_NEAR(e.angle_deg, 2, 1e-9);
  EXPECT_NEAR(e.tip_abs_mm.x(), 0.5, 1e-12);
  EXPECT_NEAR(e.tip_abs_mm.y(), 1, 1e-12);
  EXPECT_NEAR(e.tip_abs_mm.z(), 0, 1e-12);
  const auto same = ComputePoseErrors(truth, {0, 0, 0}, 3 * truth, {0, 0, 0});
  EXPECT_NEAR(same.angle_deg, 0, 1e-6);
}

TEST(PoseErrors, WrapsAnglesAcrossPi) {
  const auto e = ComputePoseErrors({0, 0.01, -1}, Eigen::Vector3d::Zero(), {0, -0.01, -1},
                                   Eigen::Vector3d::Zero());
  EXPECT_NEAR(e.ori_x_deg, 2 * std::atan(0.01) * 180 / M_PI, 1e-9);
  EXPECT_NEAR(AngleBetweenDeg({1, 0, 0}, {-1, 0, 0}), 180, 1e-9);
}

}  // namespace
}  // namespace endoscale
