#include "endoscale/geometry/line2d.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

std::vector<Eigen::Vector2d> PointsOnLine(double angle, double offset, int n, double noise,
                                          std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0, noise);
  const Eigen::Vector2d dir(std::cos(angle), std::sin(angle)), normal(-dir.y(), dir.x());
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < n; ++i) {
    const double t = -100 + 200.0 * i / (n - 1);
    pts.push_back(Eigen::Vector2d(300, 200) + t * dir + (offset + gauss(rng)) * normal);
  }
  return pts;
}

TEST(Line2, FromPointsAndSignedDistance) {
  const Line2 l = Line2::Through({0, 0}, {10, 0});
  EXPECT_NEAR(std::abs(l.SignedDistance({5, 3})), 3, 1e-12);
  EXPECT_GT(l.OrientedTowards({0, -2}).SignedDistance({0, -2}), 0);
}

TEST(FitLine, TlsIsExactOnNoiselessPoints) {
  std::mt19937_64 rng(1);
  const auto pts = PointsOnLine(0.3, 0, 50, 0, rng);
  const auto fit = FitLineTls(pts);
  ASSERT_TRUE(fit);
  for (const auto& p : pts) EXPECT_NEAR(fit->line.SignedDistance(p), 0, 1e-9);
  EXPECT_NEAR(fit->extent, 200, 1e-9);
}

TEST(FitLine, RobustFitIgnoresThirtyPercentOutliers) {
  std::mt19937_64 rng(2);
  auto pts = PointsOnLine(1.1, 0, 140, 0.2, rng);
  std::uniform_real_distribution<double> u(0, 400);
  for (int i = 0; i < 60; ++i) pts.emplace_back(u(rng), u(rng));
  const auto fit = FitLineRobust(pts);
  ASSERT_TRUE(fit);
  const Line2 truth = Line2::Through(pts[0] - Eigen::Vector2d::Zero(), pts[139]);
  EXPECT_LT(std::abs(fit->line.Normal().dot(truth.Direction())), 2e-3);
  EXPECT_LT(std::abs(fit->line.SignedDistance(Eigen::Vector2d(300, 200))), 0.1);
  EXPECT_GE(fit->num_inliers, 130);
  EXPECT_LE(fit->num_inliers, 150);
}

// A sleeved shaft's silhouette: the sleeve's edge, then, past its end, the narrower part's edge,
// 3 px in at the step and tapering further in (to 15 px), wobbling as a segmenter's boundary
// does. The fit keeps the sleeve's line: its scale may not grow as the taper's first points enter
// at the Tukey cut-off, which would let in the next ones and tilt the line between the two (a
// real frame's sleeve edge went from sigma 1.2 px to 6.7 px that way).
TEST(FitLine, RobustFitDoesNotFollowATaperPastAStep) {
  int held = 0;
  for (uint64_t seed = 11; seed <= 20; ++seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> wobble(0, 1.0);
    std::vector<Eigen::Vector2d> pts;
    for (int i = 0; i < 260; ++i) pts.emplace_back(i, wobble(rng));  // the sleeve, y = 0
    for (int i = 1; i <= 140; ++i) pts.emplace_back(-i, 3 + 12.0 * i / 140 + wobble(rng));
    const auto fit = FitLineRobust(pts);
    ASSERT_TRUE(fit) << seed;
    EXPECT_LT(std::abs(fit->line.Normal().x()), 5e-3) << seed;  // 0.3 deg
    EXPECT_LT(std::abs(fit->line.SignedDistance(Eigen::Vector2d(130, 0))), 0.4) << seed;
    EXPECT_LT(fit->sigma, 1.3) << seed;
    int taper_inliers = 0;
    for (size_t i = 260; i < pts.size(); ++i) taper_inliers += fit->inliers[i];
    EXPECT_LT(taper_inliers, 20) << seed;
    held += fit->scale_held;  // the fit says it left a second structure out
  }
  EXPECT_GE(held, 2);  // the seeds whose free scale runs away (11 and 13 at least)
}

// Plain Gaussian noise, up to the RANSAC threshold's sigma, grows the IRLS scale from its
// truncated start but not past LineFitOptions::max_scale_growth: the scale is the noise's, not
// held below it.
TEST(FitLine, GaussianNoiseUpToTheThresholdKeepsItsScale) {
  for (double noise : {0.5, 1.0, 1.5}) {
    for (uint64_t seed = 21; seed <= 30; ++seed) {
      std::mt19937_64 rng(seed);
      const auto pts = PointsOnLine(0.4, 0, 260, noise, rng);
      const auto fit = FitLineRobust(pts);
      ASSERT_TRUE(fit) << noise << " " << seed;
      EXPECT_NEAR(fit->sigma / noise, 1.0, 0.2) << noise << " " << seed;
      EXPECT_GE(fit->num_inliers, 245) << noise << " " << seed;  // within 3 sigma: 99.7 %
      // At the threshold's own sigma the growth reaches 1.6x now and then (2 of these 10 seeds);
      // below it, never.
      if (noise <= 1.0) EXPECT_FALSE(fit->scale_held) << noise << " " << seed;
    }
  }
}

TEST(FitLine, PredictedCovarianceMatchesMonteCarlo) {
  std::mt19937_64 rng(3);
  const double sigma = 0.3;
  double sum_theta2 = 0, sum_rho2 = 0, predicted_theta = 0, predicted_rho = 0;
  const int trials = 400;
  for (int k = 0; k < trials; ++k) {
    const auto pts = PointsOnLine(0.7, 0, 80, sigma, rng);
    const auto fit = FitLineRobust(pts);
    ASSERT_TRUE(fit);
    const Eigen::Vector2d dir(std::cos(0.7), std::sin(0.7));
    const double theta_error = std::asin(fit->line.Normal().dot(dir));
    sum_theta2 += theta_error * theta_error;
    const double rho_error = fit->line.SignedDistance(Eigen::Vector2d(300, 200));
    sum_rho2 += rho_error * rho_error;
    predicted_theta += fit->var_theta;
    predicted_rho += fit->var_rho;
  }
  const double ratio_theta = std::sqrt(sum_theta2 / predicted_theta);
  const double ratio_rho = std::sqrt(sum_rho2 / predicted_rho);
  EXPECT_GT(ratio_theta, 0.85);
  EXPECT_LT(ratio_theta, 1.15);
  EXPECT_GT(ratio_rho, 0.85);
  EXPECT_LT(ratio_rho, 1.15);
}

TEST(FitLine, PerturbedRotatesAboutTheCentroid) {
  std::mt19937_64 rng(4);
  const auto fit = *FitLineTls(PointsOnLine(0.2, 0, 20, 0, rng));
  const Line2 moved = fit.Perturbed(0.01, 0);
  EXPECT_NEAR(moved.SignedDistance(fit.centroid), 0, 1e-9);
  const Line2 shifted = fit.Perturbed(0, 0.5);
  EXPECT_NEAR(std::abs(shifted.SignedDistance(fit.centroid)), 0.5, 1e-9);
}

TEST(FitLine, OptionsAreChecked) {
  LineFitOptions options;
  options.max_scale_growth = 0.5;  // below 1 would hold every fit's scale below its start
  EXPECT_THROW(options.Check(), InputError);
  options.max_scale_growth = 0;  // off
  EXPECT_NO_THROW(options.Check());
  options = {};
  options.ransac_threshold = 0;
  EXPECT_THROW(options.Check(), InputError);
}

TEST(FitLine, TooFewPointsIsAResult) {
  const auto fit = FitLineRobust({{0, 0}, {1, 1}});
  ASSERT_FALSE(fit);
  EXPECT_EQ(fit.error().status, Status::kInsufficientData);
  EXPECT_FALSE(FitLineTls({{1, 1}, {1, 1}, {1, 1}}));
}

}  // namespace
}  // namespace endoscale
