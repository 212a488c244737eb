#include "endoscale/geometry/axis_uncertainty.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

namespace endoscale {
namespace {

// Points along the true edges in ideal pixels, with isotropic noise, fitted; the spread of the
// solved directions over many trials must match the propagated uncertainty.
TEST(AxisUncertainty, PredictedDirectionStdMatchesMonteCarlo) {
  Eigen::Matrix3d K;
  K << 600, 0, 320, 0, 600, 256, 0, 0, 1;
  const CylinderAxis truth = CylinderAxis::Through({0, 0, 70}, {0.8, 0.2, -0.55}, 4.5);
  const auto normals = *EdgeNormalsFromAxis(truth);
  std::mt19937_64 rng(17);
  std::normal_distribution<double> gauss(0, 0.25);
  double sum_err2 = 0, sum_pred2 = 0;
  const int trials = 300;
  for (int k = 0; k < trials; ++k) {
    LineFit fits[2];
    for (int s = 0; s < 2; ++s) {
      const Eigen::Vector3d l = K.inverse().transpose() * normals[s];
      const Line2 line = Line2::FromHomogeneous(l);
      const Eigen::Vector2d foot = -line.coeffs.z() * line.Normal();
      std::vector<Eigen::Vector2d> pts;
      for (int i = 0; i < 150; ++i) {
        const Eigen::Vector2d on =
            foot + (line.Direction().dot(Eigen::Vector2d(320, 256)) - 75 + i) * line.Direction();
        pts.push_back(on + gauss(rng) * line.Normal());
      }
      fits[s] = *FitLineRobust(pts);
      if (fits[s].line.Normal().dot(line.Normal()) < 0) fits[s].line.coeffs *= -1;
    }
    auto solved = AxisFromEdgeNormals(IdealLineToNormal(fits[0].line, K),
                                      IdealLineToNormal(fits[1].line, K), 4.5);
    ASSERT_TRUE(solved);
    if (solved->direction.dot(truth.direction) < 0) *solved = solved->Flipped();
    const double err = std::acos(std::min(1.0, solved->direction.dot(truth.direction)));
    sum_err2 += err * err;
    const auto u = PropagateEdgeUncertainty(fits[0], fits[1], K, *solved, 0);
    ASSERT_TRUE(u);
    EXPECT_GT(u->angular_width_deg, 0);
    const double pred = u->direction_std_deg * M_PI / 180;
    sum_pred2 += pred * pred;
  }
  const double ratio = std::sqrt(sum_err2 / sum_pred2);
  EXPECT_GT(ratio, 0.7) << "uncertainty overestimated";
  EXPECT_LT(ratio, 1.3) << "uncertainty underestimated";
}

// sigma_px of the image along the axis is sigma_px / (pixels per mm) mm along it: nothing
// across, and the farther (smaller in the image) the shaft, the larger.
TEST(AxisUncertainty, AxialPositionUncertaintyIsAlongTheAxisInMm) {
  const Camera camera(CameraParams{640, 512, 500, 500, 320, 256, DistortionModel::kNone, {}});
  for (double z : {50.0, 100.0}) {
    // Parallel to the image plane: 500 / z pixels per mm.
    const CylinderAxis axis = CylinderAxis::Through({0, 0, z}, {1, 0, 0}, 4);
    AxisUncertainty u;
    AddAxialPositionUncertainty(u, axis, camera, 0, 2.0);
    const double sigma_mm = 2.0 / (500 / z);
    EXPECT_NEAR(u.point_std_mm.x(), sigma_mm, 1e-6 * sigma_mm) << z;
    EXPECT_NEAR(u.point_std_mm.y(), 0, 1e-12);
    EXPECT_NEAR(u.point_std_mm.z(), 0, 1e-12);
  }
  // Nothing to add: no sigma, or the axis behind the camera.
  AxisUncertainty u;
  AddAxialPositionUncertainty(u, CylinderAxis::Through({0, 0, 50}, {1, 0, 0}, 4), camera, 0, 0);
  EXPECT_EQ(u.point_std_mm.norm(), 0);
  AddAxialPositionUncertainty(u, CylinderAxis::Through({0, 0, -50}, {1, 0, 0}, 4), camera, 0, 2);
  EXPECT_EQ(u.point_std_mm.norm(), 0);
}

}  // namespace
}  // namespace endoscale
