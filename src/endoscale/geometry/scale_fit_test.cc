#include "endoscale/geometry/scale_fit.h"

#include <gtest/gtest.h>

#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

std::vector<ScaleSample> Samples(DepthSpace space, double eta, double gamma, double z_min,
                                 double z_max, int n, double noise, std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0, noise);
  std::vector<ScaleSample> out;
  for (int i = 0; i < n; ++i) {
    const double z = z_min + (z_max - z_min) * i / (n - 1);
    const double f = space == DepthSpace::kDepth ? z : 1 / z;
    out.push_back({eta * f + gamma + gauss(rng), z, 1});
  }
  return out;
}

TEST(FitScale, RecoversAnAffineMapInBothSpaces) {
  std::mt19937_64 rng(1);
  for (DepthSpace space : {DepthSpace::kDepth, DepthSpace::kInverseDepth}) {
    for (ScaleEstimator estimator : {ScaleEstimator::kLeastSquares, ScaleEstimator::kRobust}) {
      const double eta = space == DepthSpace::kDepth ? 0.013 : 4.2;
      const auto samples = Samples(space, eta, 0.07, 40, 90, 60, 0, rng);
      ScaleFitOptions options;
      options.space = space;
      options.estimator = estimator;
      const auto fit = FitScale(samples, options);
      ASSERT_TRUE(fit);
      EXPECT_EQ(fit->model, ScaleModel::kAffine);
      EXPECT_NEAR(fit->eta, eta, 1e-9 * eta);
      EXPECT_NEAR(fit->gamma, 0.07, 1e-9);
      EXPECT_NEAR(fit->MetricDepth(eta * (space == DepthSpace::kDepth ? 55 : 1 / 55.0) + 0.07), 55,
                  1e-6);
    }
  }
}

TEST(FitScale, RobustFitResistsOutliersLeastSquaresDoesNot) {
  std::mt19937_64 rng(2);
  auto samples = Samples(DepthSpace::kInverseDepth, 4.0, 0.02, 40, 100, 80, 0.0005, rng);
  for (int i = 0; i < 12; ++i) samples[i * 6].relative += 0.05;  // specular highlights
  ScaleFitOptions options;
  options.estimator = ScaleEstimator::kLeastSquares;
  const auto ls = FitScale(samples, options);
  options.estimator = ScaleEstimator::kRobust;
  const auto robust = FitScale(samples, options);
  ASSERT_TRUE(ls && robust);
  EXPECT_LT(std::abs(robust->eta - 4.0), 0.03 * 4.0);
  EXPECT_GT(std::abs(ls->eta - 4.0), std::abs(robust->eta - 4.0));
  EXPECT_LT(robust->inliers, robust->samples);
}

TEST(FitScale, NarrowDepthRangeFallsBackToScaleOnlyWithAReason) {
  std::mt19937_64 rng(3);
  const auto samples = Samples(DepthSpace::kDepth, 0.02, 0, 80, 81, 40, 1e-6, rng);
  ScaleFitOptions options;
  options.space = DepthSpace::kDepth;
  const auto fit = FitScale(samples, options);
  ASSERT_TRUE(fit);
  EXPECT_EQ(fit->model, ScaleModel::kScaleOnly);
  EXPECT_EQ(fit->gamma, 0);
  EXPECT_NEAR(fit->eta, 0.02, 1e-4);
  EXPECT_NE(fit->note.find("scale-only"), std::string::npos);
}

TEST(FitScale, TooFewSamplesAndWrongSpaceAreResults) {
  std::mt19937_64 rng(4);
  const auto few = Samples(DepthSpace::kDepth, 1, 0, 40, 90, 5, 0, rng);
  const auto fit = FitScale(few);
  ASSERT_FALSE(fit);
  EXPECT_EQ(fit.error().status, Status::kInsufficientData);
  // A map that falls with inverse depth (a depth map fitted as disparity) gives eta < 0.
  auto decreasing = Samples(DepthSpace::kInverseDepth, -3, 1, 40, 90, 30, 0, rng);
  const auto wrong = FitScale(decreasing);
  ASSERT_FALSE(wrong);
  EXPECT_EQ(wrong.error().status, Status::kDegenerate);
}

TEST(FitScale, OptionsValidateThemselves) {
  ScaleFitOptions options;
  options.min_samples = 1;
  EXPECT_THROW(options.Check(), InputError);
  options = {};
  options.huber_k = 0;
  EXPECT_THROW(FitScale({}, options), InputError);
}

}  // namespace
}  // namespace endoscale
