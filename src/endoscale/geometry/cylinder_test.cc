#include "endoscale/geometry/cylinder.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

namespace endoscale {
namespace {

// A random shaft in front of the camera: its closest-to-camera... a point 30-200 mm ahead,
// any direction, radius 1-6 mm, camera at least 1.5 R from the axis.
CylinderAxis RandomAxis(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  for (;;) {
    const Eigen::Vector3d p(40 * u(rng), 40 * u(rng), 115 + 85 * u(rng));
    const Eigen::Vector3d a = Eigen::Vector3d(u(rng), u(rng), u(rng));
    const double radius = 3.5 + 2.5 * u(rng);
    if (a.norm() < 0.1) continue;
    const CylinderAxis axis = CylinderAxis::Through(p, a, radius);
    if (axis.Distance() > 1.5 * radius) return axis;
  }
}

TEST(Cylinder, ForwardInverseRoundTripOnRandomPoses) {
  std::mt19937_64 rng(20240);
  int checked = 0;
  for (int i = 0; i < 2000; ++i) {
    const CylinderAxis truth = RandomAxis(rng);
    const auto normals = EdgeNormalsFromAxis(truth);
    ASSERT_TRUE(normals);
    // Both normals are unit and tangent: n . P = R for axis points, n . a = 0.
    for (const auto& n : *normals) {
      EXPECT_NEAR(n.norm(), 1, 1e-12);
      EXPECT_NEAR(n.dot(truth.point), truth.radius_mm, 1e-9);
      EXPECT_NEAR(n.dot(truth.direction), 0, 1e-12);
    }
    // The paper's form: l+- = (I +- alpha [a]x) m, alpha = R / sqrt(d^2 - R^2), up to scale.
    const Eigen::Vector3d m = truth.Moment();
    const double d = m.norm(),
                 alpha = truth.radius_mm / std::sqrt(d * d - truth.radius_mm * truth.radius_mm);
    const Eigen::Vector3d l_plus = m + alpha * truth.direction.cross(m);
    EXPECT_NEAR(l_plus.normalized().cross((*normals)[0]).norm(), 0, 1e-9);

    const auto solved = AxisFromEdgeNormals((*normals)[0], (*normals)[1], truth.radius_mm);
    if (!solved) continue;  // shafts subtending under 0.2 deg are refused, tested below
    ++checked;
    const CylinderAxis oriented =
        solved->direction.dot(truth.direction) < 0 ? solved->Flipped() : *solved;
    EXPECT_NEAR((oriented.direction - truth.direction).norm(), 0, 1e-9);
    EXPECT_NEAR((oriented.point - truth.point).norm(), 0, 1e-9 * truth.point.norm());
  }
  EXPECT_GE(checked, 1000);
}

TEST(Cylinder, EdgeNormalsAnyScaleGiveTheSameAxis) {
  std::mt19937_64 rng(3);
  const CylinderAxis truth = RandomAxis(rng);
  const auto n = *EdgeNormalsFromAxis(truth);
  const auto a = *AxisFromEdgeNormals(n[0], n[1], truth.radius_mm);
  const auto b = *AxisFromEdgeNormals(7.5 * n[0], 0.01 * n[1], truth.radius_mm);
  EXPECT_NEAR((a.point - b.point).norm(), 0, 1e-10);
}

TEST(Cylinder, CameraInsideTheCylinderIsRefused) {
  const auto axis = CylinderAxis::Through({0, 0, 3}, {1, 0, 0}, 4.5);
  const auto normals = EdgeNormalsFromAxis(axis);
  ASSERT_FALSE(normals);
  EXPECT_EQ(normals.error().status, Status::kDegenerate);
}

TEST(Cylinder, FarToolWithCoincidentEdgesIsRefusedNotNaN) {
  // 4.5 mm at 3 m subtends 0.17 deg.
  const auto axis = CylinderAxis::Through({0, 0, 3000}, {1, 0.3, 0}, 4.5);
  const auto n = *EdgeNormalsFromAxis(axis);
  const auto solved = AxisFromEdgeNormals(n[0], n[1], 4.5);
  ASSERT_FALSE(solved);
  EXPECT_EQ(solved.error().status, Status::kDegenerate);
  EXPECT_NE(solved.error().reason.find("coincide"), std::string::npos);
  // Identical normals (the same line twice).
  EXPECT_FALSE(AxisFromEdgeNormals(n[0], n[0], 4.5));
  EXPECT_FALSE(AxisFromEdgeNormals(n[0], Eigen::Vector3d::Zero(), 4.5));
  EXPECT_FALSE(AxisFromEdgeNormals(n[0], Eigen::Vector3d::Constant(NAN), 4.5));
}

TEST(Cylinder, ClosestAxisPointMatchesBruteForce) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (int i = 0; i < 200; ++i) {
    const CylinderAxis axis = RandomAxis(rng);
    const Eigen::Vector2d ray(u(rng), u(rng));
    const auto tip = ClosestAxisPointToRay(axis, ray);
    if (!tip) continue;
    // Brute force: minimise |P0 + s a - t r| over a fine grid of s, then refine.
    const Eigen::Vector3d r = ray.homogeneous();
    auto distance = [&](double s) {
      const Eigen::Vector3d p = axis.point + s * axis.direction;
      return (p - p.dot(r) / r.dot(r) * r).norm();
    };
    double best_s = 0, best = 1e300;
    for (double s = -2000; s <= 2000; s += 0.5) {
      if (distance(s) < best) best = distance(s), best_s = s;
    }
    double lo = best_s - 0.5, hi = best_s + 0.5;
    for (int k = 0; k < 200; ++k) {
      const double m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
      (distance(m1) < distance(m2) ? hi : lo) = (distance(m1) < distance(m2) ? m2 : m1);
    }
    const Eigen::Vector3d brute = axis.point + 0.5 * (lo + hi) * axis.direction;
    if (brute.z() <= 0) continue;
    EXPECT_NEAR((*tip - brute).norm(), 0, 1e-4);  // the brute force is flat at its minimum
  }
}

TEST(Cylinder, TipRayAlongTheAxisIsDegenerate) {
  // The tool points straight at the camera: the tip ray runs along the axis.
  const auto axis = CylinderAxis::Through({0, 0, 80}, {0.1, 0.05, -1}, 4.5);
  const Eigen::Vector3d on_axis = axis.point + 30 * axis.direction;
  const auto tip = ClosestAxisPointToRay(axis, on_axis.head<2>() / on_axis.z());
  ASSERT_FALSE(tip);
  EXPECT_EQ(tip.error().status, Status::kDegenerate);
}

TEST(Cylinder, SurfaceDepthMatchesBruteForceMarching) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  int hits = 0;
  for (int i = 0; i < 300; ++i) {
    const CylinderAxis axis = RandomAxis(rng);
    const Eigen::Vector2d ray(u(rng), u(rng));
    const auto z = CylinderSurfaceDepth(axis, ray);
    const Eigen::Vector3d r = ray.homogeneous();
    auto radial = [&](double t) {
      const Eigen::Vector3d q = t * r - axis.point;
      return (q - q.dot(axis.direction) * axis.direction).norm() - axis.radius_mm;
    };
    // March in small steps to the first sign change, then bisect.
    double found = -1;
    for (double t = 1e-3; t < 500; t += 0.01) {
      if (radial(t) <= 0) {
        double lo = t - 0.01, hi = t;
        for (int k = 0; k < 60; ++k) ((radial(0.5 * (lo + hi)) > 0) ? lo : hi) = 0.5 * (lo + hi);
        found = 0.5 * (lo + hi);
        break;
      }
    }
    if (found < 0) {
      EXPECT_FALSE(z && *z < 499) << "surface reported where the ray misses it";
      continue;
    }
    ASSERT_TRUE(z);
    EXPECT_NEAR(*z, found, 1e-7);
    ++hits;
  }
  EXPECT_GT(hits, 15);
}

TEST(Cylinder, SurfaceDepthFailsWithAReason) {
  const auto axis = CylinderAxis::Through({0, 0, 80}, {1, 0, 0}, 4.5);
  EXPECT_FALSE(CylinderSurfaceDepth(axis, {0, 0.5}));  // misses
  const auto behind = CylinderAxis::Through({0, 0, -80}, {1, 0, 0}, 4.5);
  EXPECT_FALSE(CylinderSurfaceDepth(behind, {0, 0}));  // behind the camera
  const auto parallel = CylinderAxis::Through({0, 0, 80}, {0, 0, 1}, 4.5);
  EXPECT_FALSE(CylinderSurfaceDepth(parallel, {0, 0}));
  const auto hit = CylinderSurfaceDepth(axis, {0, 0});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(*hit, 80 - 4.5, 1e-12);
}

// A ray through a surface point sees that point's axial coordinate; a ray through an axis
// point just outside the silhouette sees the nearest axis point's.
TEST(Cylinder, AxialCoordinateSeenOnAndBesideTheSurface) {
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> u(-1, 1);
  int on_surface = 0;
  for (int i = 0; i < 500; ++i) {
    const CylinderAxis axis = RandomAxis(rng);
    const double s = 30 * u(rng);
    const Eigen::Vector3d centre = axis.point + s * axis.direction;
    if (centre.z() < axis.radius_mm + 5) continue;
    // The surface point facing the camera at s: the first intersection of its ray.
    Eigen::Vector3d towards = -centre - (-centre).dot(axis.direction) * axis.direction;
    const Eigen::Vector3d p = centre + axis.radius_mm * towards.normalized();
    const auto seen = AxialCoordinateSeen(axis, (p / p.z()).head<2>());
    ASSERT_TRUE(seen);
    EXPECT_NEAR(*seen, s, 1e-6);
    ++on_surface;
  }
  EXPECT_GT(on_surface, 200);
  // Beside it: an axis 10 mm to the side of the ray through its point at s = 0 (camera-facing
  // offset), seen from (0, 0): the ray misses, the nearest axis point is s = 0.
  const CylinderAxis beside = CylinderAxis::Through({10, 0, 100}, {0, 1, 0}, 2);
  const auto s = AxialCoordinateSeen(beside, Eigen::Vector2d(0, 0));
  ASSERT_TRUE(s);
  EXPECT_NEAR(*s, 0, 1e-9);
  // Along the axis, towards the camera: neither exists.
  const CylinderAxis end_on = CylinderAxis::Through({0, 0, 100}, {0, 0, 1}, 2);
  EXPECT_FALSE(AxialCoordinateSeen(end_on, Eigen::Vector2d(0, 0)));
}

// Whatever the solver's sign, the oriented direction points away from the distal end the image
// shows; with the distal direction reversed, so is the axis.
TEST(Cylinder, OrientAwayFromTipFollowsTheImage) {
  const Camera camera(CameraParams{640, 512, 520, 515, 320, 256, DistortionModel::kNone, {}});
  std::mt19937_64 rng(5);
  int checked = 0;
  for (int i = 0; i < 300; ++i) {
    const CylinderAxis axis = RandomAxis(rng);
    const Eigen::Vector3d tip = axis.point;  // the shaft runs from here along +direction
    const Eigen::Vector3d back = axis.point + 20 * axis.direction;
    if (tip.z() < 20 || back.z() < 20) continue;
    const Eigen::Vector2d tip_px = camera.ProjectToPixel(tip),
                          back_px = camera.ProjectToPixel(back);
    if ((tip_px - back_px).norm() < 5) continue;  // seen end-on: the image cannot tell
    const Eigen::Vector2d centroid_px = camera.ProjectToPixel(axis.point + 10 * axis.direction);
    const Eigen::Vector2d distal_px = (tip_px - back_px).normalized();
    for (const CylinderAxis& given : {axis, axis.Flipped()}) {
      const CylinderAxis oriented = OrientAwayFromTip(given, camera, centroid_px, distal_px);
      EXPECT_GT(oriented.direction.dot(axis.direction), 0.999);
      const CylinderAxis reversed = OrientAwayFromTip(given, camera, centroid_px, -distal_px);
      EXPECT_LT(reversed.direction.dot(axis.direction), -0.999);
    }
    ++checked;
  }
  EXPECT_GT(checked, 100);
}

}  // namespace
}  // namespace endoscale
