#include "endoscale/geometry/line2d.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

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

TEST(FitLine, TooFewPointsIsAResult) {
  const auto fit = FitLineRobust({{0, 0}, {1, 1}});
  ASSERT_FALSE(fit);
  EXPECT_EQ(fit.error().status, Status::kInsufficientData);
  EXPECT_FALSE(FitLineTls({{1, 1}, {1, 1}, {1, 1}}));
}

}  // namespace
}  // namespace endoscale
