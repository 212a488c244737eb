#include "endoscale/synth/shaft_look.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

namespace endoscale {
namespace {

// A shaft along the camera's x axis, 50 mm in front of it, and a point on its side at `along_mm`
// behind the tip and `angle_rad` about the axis (from the reference ShaftSurfaceAt uses).
struct TestShaft {
  Eigen::Vector3d tip_cam{0, 0, 50}, axis_cam{1, 0, 0};
  double radius_mm = 4;
  Eigen::Vector3d PointAt(double along_mm, double angle_rad) const {
    const Eigen::Vector3d e1 = axis_cam.unitOrthogonal(), e2 = axis_cam.cross(e1);
    return tip_cam + along_mm * axis_cam +
           radius_mm * (std::cos(angle_rad) * e1 + std::sin(angle_rad) * e2);
  }
};

ShaftLook BandedLook() {
  ShaftLook look;
  look.albedo = Eigen::Vector3d::Constant(0.03);
  look.sleeve_begin_mm = 2;
  look.sleeve_end_mm = 10;
  look.sleeve_albedo = Eigen::Vector3d::Constant(0.4);
  look.print_begin_mm = 20;
  look.print_end_mm = 35;
  look.print_angle_rad = 0.5;
  look.print_arc_rad = 1.5;
  look.print_cell_mm = 0.6;
  look.print_albedo = Eigen::Vector3d::Constant(0.7);
  look.print_pattern = 5;
  return look;
}

TEST(ShaftSurfaceAt, TheSleeveCoversItsBandAllRound) {
  const TestShaft shaft;
  const ShaftLook look = BandedLook();
  for (double along = 0; along < 15; along += 0.25) {
    for (double angle = -M_PI; angle < M_PI; angle += 0.1) {
      const ShaftSurface s = ShaftSurfaceAt(look, shaft.tip_cam, shaft.axis_cam, shaft.radius_mm, 0,
                                            shaft.PointAt(along, angle));
      const bool in_sleeve = along >= 2 && along < 10;
      EXPECT_DOUBLE_EQ(s.albedo[0], in_sleeve ? 0.4 : 0.03) << along << " mm, " << angle;
    }
  }
}

TEST(ShaftSurfaceAt, MarksLieOnlyInTheirBandAndArcAndTurnWithTheRoll) {
  const TestShaft shaft;
  const ShaftLook look = BandedLook();
  for (const double roll : {0.0, 1.0}) {
    int inside = 0, marked_inside = 0;
    for (double along = 12; along < 45; along += 0.1) {
      for (double angle = -M_PI; angle < M_PI; angle += 0.02) {
        const ShaftSurface s = ShaftSurfaceAt(look, shaft.tip_cam, shaft.axis_cam, shaft.radius_mm,
                                              roll, shaft.PointAt(along, angle));
        const bool marked = s.albedo[0] == 0.7;
        const double offset = std::remainder(angle - roll - look.print_angle_rad, 2 * M_PI);
        const bool in_band = along >= 20 && along < 35 && std::abs(offset) <= 0.75;
        if (!in_band) {
          EXPECT_FALSE(marked) << along << " mm, " << angle << " rad, roll " << roll;
          continue;
        }
        ++inside;
        marked_inside += marked;
      }
    }
    // Glyphs: 3 of 4 cells along, 5 of 6 around, about half of those on.
    const double fraction = static_cast<double>(marked_inside) / inside;
    EXPECT_GT(fraction, 0.2) << "roll " << roll;
    EXPECT_LT(fraction, 0.5) << "roll " << roll;
  }
}

TEST(ShaftSurfaceAt, RingMarksAreEveryThirdCell) {
  const TestShaft shaft;
  ShaftLook look = BandedLook();
  look.print_pattern = 6;  // a multiple of 3: rings
  for (double along = 20.05; along < 35; along += 0.1) {
    const ShaftSurface s = ShaftSurfaceAt(look, shaft.tip_cam, shaft.axis_cam, shaft.radius_mm, 0,
                                          shaft.PointAt(along, 0.5));
    const int cell = static_cast<int>(std::floor((along - 20) / 0.6));
    EXPECT_EQ(s.albedo[0] == 0.7, cell % 3 == 0) << along << " mm";
  }
}

TEST(ShaftSurfaceAt, WearVariesTheFinishWithinItsAmplitudeWithoutASeam) {
  const TestShaft shaft;
  ShaftLook look;  // no sleeve, no marks
  look.albedo = Eigen::Vector3d::Constant(0.2);
  look.wear = 0.5;
  look.wear_along_mm = 4;
  look.wear_around_mm = 0.7;
  double lo = 1, hi = 0, sum = 0;
  int n = 0;
  for (double along = 0; along < 40; along += 0.37) {
    for (double angle = -M_PI; angle < M_PI; angle += 0.05) {
      const double albedo = ShaftSurfaceAt(look, shaft.tip_cam, shaft.axis_cam, shaft.radius_mm, 0,
                                           shaft.PointAt(along, angle))
                                .albedo[0];
      lo = std::min(lo, albedo);
      hi = std::max(hi, albedo);
      sum += albedo;
      ++n;
    }
    // Either side of the angle's wrap the albedo is continuous.
    const double before = ShaftSurfaceAt(look, shaft.tip_cam, shaft.axis_cam, shaft.radius_mm, 0,
                                         shaft.PointAt(along, M_PI - 1e-6))
                              .albedo[0];
    const double after = ShaftSurfaceAt(look, shaft.tip_cam, shaft.axis_cam, shaft.radius_mm, 0,
                                        shaft.PointAt(along, -M_PI + 1e-6))
                             .albedo[0];
    EXPECT_NEAR(before, after, 1e-4) << along << " mm";
  }
  EXPECT_GE(lo, 0.2 * 0.5 - 1e-12);
  EXPECT_LE(hi, 0.2 * 1.5 + 1e-12);
  EXPECT_GT(hi - lo, 0.1);  // it does vary
  EXPECT_NEAR(sum / n, 0.2, 0.02);
}

TEST(RandomShaftLook, FinishesSleevesAndMarksAreDrawnInTheirRanges) {
  std::mt19937_64 rng(42);
  int dark = 0, sleeves = 0, prints = 0;
  constexpr int kLooks = 2000;
  for (int i = 0; i < kLooks; ++i) {
    const ShaftLook look = RandomShaftLook(rng);
    EXPECT_GE(look.albedo.minCoeff(), 0.01);
    EXPECT_LE(look.albedo.maxCoeff(), 0.8);
    dark += look.albedo.mean() < 0.06;
    if (look.sleeve_end_mm > look.sleeve_begin_mm) {
      ++sleeves;
      EXPECT_GE(look.sleeve_begin_mm, 0);
      EXPECT_LE(look.sleeve_end_mm, 28);
    }
    if (look.print_end_mm > look.print_begin_mm) {
      ++prints;
      EXPECT_GE(look.print_begin_mm, std::max(0.0, look.sleeve_end_mm) + 1);
      EXPECT_LE(look.print_end_mm, 68);
      // Light marks on a dark finish, dark ones on a light finish: always a contrast.
      EXPECT_GT(std::abs(look.print_albedo.mean() - look.albedo.mean()), 0.1);
    }
  }
  EXPECT_NEAR(dark / static_cast<double>(kLooks), 0.40, 0.04);
  EXPECT_NEAR(sleeves / static_cast<double>(kLooks), 0.5, 0.04);
  EXPECT_NEAR(prints / static_cast<double>(kLooks), 0.5, 0.04);
}

}  // namespace
}  // namespace endoscale
