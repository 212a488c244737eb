#include "endoscale/synth/tissue.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/core.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

CavityModel SphereWithOneTube() {
  CavityModel cavity;
  cavity.radii = Eigen::Vector3d::Constant(60);
  CavityModel::Tube tube;
  tube.pole = Eigen::Vector3d::UnitY();
  tube.centre = Eigen::Vector3d::UnitZ();
  tube.half_length = 0.5;
  tube.half_width = 0.1;
  tube.height = 0.08;
  cavity.tubes.push_back(tube);
  return cavity;
}

Eigen::Vector3d AlongTheCircle(double along, double offset) {  // pole y, centre z
  return Eigen::Vector3d(std::sin(along) * std::cos(offset), std::sin(offset),
                         std::cos(along) * std::cos(offset));
}

TEST(CavityTube, BulgesIntoTheCavityOnItsCrestAndNowhereElse) {
  const CavityModel cavity = SphereWithOneTube();
  const CavityModel::Tube& tube = cavity.tubes[0];
  // On the crest, anywhere along the arc: the full height. pole x centre is -x, so positive
  // angles along it run towards -x; the profile is symmetric either way.
  for (double along : {-0.5, -0.2, 0.0, 0.3, 0.5}) {
    EXPECT_NEAR(cavity.Radius(AlongTheCircle(along, 0)), 60 * (1 - 0.08), 1e-9) << along;
  }
  // Half way across: (1 - 0.25)^2 of it.
  EXPECT_NEAR(tube.Profile(AlongTheCircle(0.1, 0.05)), 0.5625, 1e-9);
  EXPECT_NEAR(tube.Profile(AlongTheCircle(0.1, -0.05)), 0.5625, 1e-9);
  // Past the width, past the rounded ends, and on the far side of the sphere: the bare wall.
  EXPECT_NEAR(cavity.Radius(AlongTheCircle(0.2, 0.1001)), 60, 1e-9);
  EXPECT_NEAR(cavity.Radius(AlongTheCircle(0.6001, 0)), 60, 1e-9);
  EXPECT_NEAR(cavity.Radius(AlongTheCircle(0.0, 0) * -1), 60, 1e-9);
  // The rounded end: half the width past it, on the line, as half way across.
  EXPECT_NEAR(tube.Profile(AlongTheCircle(0.55, 0)), 0.5625, 1e-9);
}

TEST(CavityTube, MeetsTheWallWithoutAStepAndFollowsItsMeander) {
  CavityModel cavity = SphereWithOneTube();
  CavityModel::Tube& tube = cavity.tubes[0];
  // Zero slope at the flank: the radius changes by O(eps^2) there.
  const double eps = 1e-3;
  EXPECT_LT(60 - cavity.Radius(AlongTheCircle(0, 0.1 - eps)), 60 * 0.08 * 1e-3);  // 4e-4 of it
  tube.meander_amplitude = 0.05;
  tube.meander_frequency = 3;
  tube.meander_phase = 0.7;
  for (double along : {-0.4, 0.0, 0.25}) {
    // The crest moves with the meander: m(a) with a measured along pole x centre.
    const double a = std::atan2(tube.pole.cross(tube.centre).dot(AlongTheCircle(along, 0)),
                                tube.centre.dot(AlongTheCircle(along, 0)));
    const double m = 0.05 * std::sin(3 * a + 0.7);
    EXPECT_NEAR(tube.Profile(AlongTheCircle(along, m)), 1, 1e-9) << along;
  }
}

TEST(CavityTube, RandomTubesAreSeededBoundedAndValidated) {
  for (uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    std::mt19937_64 a(seed), b(seed);
    CavityModel ca, cb;
    AddRandomTubes(a, 6, ca);
    AddRandomTubes(b, 6, cb);
    ASSERT_EQ(ca.tubes.size(), cb.tubes.size());
    EXPECT_LE(ca.tubes.size(), 6u);
    for (size_t k = 0; k < ca.tubes.size(); ++k) {
      const CavityModel::Tube& t = ca.tubes[k];
      EXPECT_EQ(t.pole, cb.tubes[k].pole);
      EXPECT_NEAR(t.pole.norm(), 1, 1e-12);
      EXPECT_NEAR(t.pole.dot(t.centre), 0, 1e-12);
      const double radius_mm = t.half_width * ca.radii.mean();
      EXPECT_GE(radius_mm, 4);
      EXPECT_LE(radius_mm, 12);
      EXPECT_LE(t.height, t.half_width);  // flattened, never taller than wide
    }
  }
  std::mt19937_64 rng(1);
  CavityModel cavity;
  EXPECT_THROW(AddRandomTubes(rng, 9, cavity), InputError);
  EXPECT_THROW(AddRandomTubes(rng, -1, cavity), InputError);
}

// Fat: yellow texels (green well above a third of red, blue under half the green, bright).
double FatShare(const cv::Mat& texels) {
  long fat = 0;
  for (int y = 0; y < texels.rows; ++y) {
    for (int x = 0; x < texels.cols; ++x) {
      const cv::Vec4b t = texels.at<cv::Vec4b>(y, x);
      fat += t[1] > 0.5 * t[2] && t[0] < 0.6 * t[1] && t[2] > 150;
    }
  }
  return static_cast<double>(fat) / texels.total();
}

TEST(TissueTexture, TheSurgicalWallHasFatOnMostSeedsAndTheSameSeedGivesTheSameWall) {
  int with_fat = 0;
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    std::mt19937_64 classic_rng(seed), surgical_rng(seed), extra(seed + 100);
    const TissueTexture classic = RandomTissueTexture(classic_rng, 512, 256);
    const TissueTexture surgical = RandomTissueTexture(surgical_rng, 512, 256, &extra);
    std::mt19937_64 again(seed);
    EXPECT_EQ(cv::norm(classic.texels, RandomTissueTexture(again, 512, 256).texels, cv::NORM_INF),
              0);
    with_fat += FatShare(surgical.texels) > FatShare(classic.texels) + 0.005;
  }
  EXPECT_GE(with_fat, 3);  // 70 % of walls, 3-30 % of each
}

TEST(TissueTexture, TubesArePaintedWhereTheyBulgeAndNowhereElse) {
  std::mt19937_64 rng(7);
  TissueTexture texture = RandomTissueTexture(rng, 512, 256);
  const cv::Mat before = texture.texels.clone();
  const CavityModel cavity = SphereWithOneTube();
  std::mt19937_64 paint_rng(3);
  PaintTubes(cavity, paint_rng, texture);
  long inside = 0, changed_inside = 0, changed_outside = 0;
  for (int y = 0; y < before.rows; ++y) {
    for (int x = 0; x < before.cols; ++x) {
      const Eigen::Vector3d d =
          CavityModel::Direction((x + 0.5) / before.cols, (y + 0.5) / before.rows);
      const bool changed = before.at<cv::Vec4b>(y, x) != texture.texels.at<cv::Vec4b>(y, x);
      if (cavity.tubes[0].Profile(d) > 0.25) {
        ++inside;
        changed_inside += changed;
      } else if (cavity.tubes[0].Profile(d) == 0) {
        changed_outside += changed;
      }
    }
  }
  EXPECT_GT(inside, 200);
  EXPECT_GT(changed_inside, 0.95 * inside);
  EXPECT_EQ(changed_outside, 0);
}

}  // namespace
}  // namespace endoscale
