#include "endoscale/geometry/scale_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

double Feature(DepthSpace space, double z) { return space == DepthSpace::kDepth ? z : 1 / z; }

// Samples of D = eta f(z) + gamma over z in [z_min, z_max], plus additive noise.
std::vector<ScaleSample> Samples(DepthSpace space, double eta, double gamma, double z_min,
                                 double z_max, int n, double noise, std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0, noise);
  std::vector<ScaleSample> out;
  for (int i = 0; i < n; ++i) {
    const double z = z_min + (z_max - z_min) * i / (n - 1);
    out.push_back({eta * Feature(space, z) + gamma + gauss(rng), z, 1});
  }
  return out;
}

// What a scale-consistent network gives on one shaft: D proportional to f(z), with an error
// that is smooth along the shaft (a tilt of `tilt` over its length, as real networks have) and
// multiplicative pixel noise; samples in `groups` equal stretches.
std::vector<ScaleSample> ShaftSamples(DepthSpace space, double eta, double z_min, double z_max,
                                      int n, double tilt, double noise, int groups,
                                      std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0, noise);
  std::vector<ScaleSample> out;
  for (int i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / (n - 1);
    const double z = z_min + (z_max - z_min) * t;
    const double error = 1 + tilt * (t - 0.5) + gauss(rng);
    out.push_back(
        {eta * Feature(space, z) * error, z, 1, 0, std::min(groups - 1, int(t * groups))});
  }
  return out;
}

TEST(FitScale, ProportionalFitRecoversTheScaleInBothSpacesWithEitherEstimator) {
  std::mt19937_64 rng(11);
  for (DepthSpace space : {DepthSpace::kDepth, DepthSpace::kInverseDepth}) {
    for (ScaleEstimator estimator : {ScaleEstimator::kLeastSquares, ScaleEstimator::kRobust}) {
      const double eta = space == DepthSpace::kDepth ? 0.013 : 4.2;
      ScaleFitOptions options;
      options.space = space;
      options.estimator = estimator;
      const auto exact = FitScale(Samples(space, eta, 0, 40, 90, 60, 0, rng), options);
      ASSERT_TRUE(exact);
      EXPECT_EQ(exact->model, ScaleModel::kScale);
      EXPECT_EQ(exact->gamma, 0);
      EXPECT_NEAR(exact->eta, eta, 1e-9 * eta);
      EXPECT_NEAR(exact->MetricDepth(eta * Feature(space, 55)), 55, 1e-6);
      EXPECT_DOUBLE_EQ(exact->log_std, options.min_log_std);  // samples agree: the floor
      // Smooth error and noise: the scale is within the error's size, never bent.
      const auto noisy =
          FitScale(ShaftSamples(space, eta, 45, 70, 300, 0.04, 0.01, 4, rng), options);
      ASSERT_TRUE(noisy);
      EXPECT_NEAR(noisy->eta / eta, 1, 0.01);
      EXPECT_EQ(noisy->gamma, 0);
      EXPECT_EQ(noisy->groups, 4);
    }
  }
}

TEST(FitScale, AffineFitWhenDeclaredRecoversEtaAndGammaInBothSpaces) {
  std::mt19937_64 rng(1);
  for (DepthSpace space : {DepthSpace::kDepth, DepthSpace::kInverseDepth}) {
    for (ScaleEstimator estimator : {ScaleEstimator::kLeastSquares, ScaleEstimator::kRobust}) {
      const double eta = space == DepthSpace::kDepth ? 0.013 : 4.2;
      const auto samples = Samples(space, eta, 0.07, 40, 90, 60, 0, rng);
      ScaleFitOptions options;
      options.space = space;
      options.model = ScaleModel::kAffine;
      options.estimator = estimator;
      const auto fit = FitScale(samples, options);
      ASSERT_TRUE(fit);
      EXPECT_EQ(fit->model, ScaleModel::kAffine);
      EXPECT_NEAR(fit->eta, eta, 1e-9 * eta);
      EXPECT_NEAR(fit->gamma, 0.07, 1e-9);
      EXPECT_NEAR(fit->MetricDepth(eta * Feature(space, 55) + 0.07), 55, 1e-6);
    }
  }
}

// The first wave's defect: one shaft's short depth range and a smooth network error made the
// affine fit's gamma extrapolate to the whole scene. The scale model keeps the tissue 2x
// farther away to within the network's own error; the affine fit does not.
TEST(FitScale, ScaleModelDoesNotExtrapolateAShaftsShiftToTheScene) {
  std::mt19937_64 rng(5);
  const double eta = 3.0;
  const auto samples =
      ShaftSamples(DepthSpace::kInverseDepth, eta, 50, 65, 400, 0.03, 0.01, 3, rng);
  ScaleFitOptions options;
  const auto scale = FitScale(samples, options);
  options.model = ScaleModel::kAffine;
  const auto affine = FitScale(samples, options);
  ASSERT_TRUE(scale && affine);
  ASSERT_EQ(affine->model, ScaleModel::kAffine);
  const double tissue_mm = 120;
  const double d = eta / tissue_mm;  // the network is right about the tissue
  EXPECT_NEAR(scale->MetricDepth(d) / tissue_mm, 1, 0.02);
  EXPECT_GT(std::abs(affine->MetricDepth(d) / tissue_mm - 1), 0.05)
      << "the affine fit should bend the map (this test's premise)";
}

TEST(FitScale, RobustFitResistsOutliersLeastSquaresDoesNot) {
  for (ScaleModel model : {ScaleModel::kScale, ScaleModel::kAffine}) {
    std::mt19937_64 rng(2);
    const double gamma = model == ScaleModel::kAffine ? 0.02 : 0;
    auto samples = Samples(DepthSpace::kInverseDepth, 4.0, gamma, 40, 100, 80, 0.0005, rng);
    for (int i = 0; i < 12; ++i) samples[i * 6].relative += 0.05;  // specular highlights
    ScaleFitOptions options;
    options.model = model;
    options.estimator = ScaleEstimator::kLeastSquares;
    const auto ls = FitScale(samples, options);
    options.estimator = ScaleEstimator::kRobust;
    const auto robust = FitScale(samples, options);
    ASSERT_TRUE(ls && robust);
    EXPECT_LT(std::abs(robust->eta - 4.0), 0.03 * 4.0) << ToString(model);
    EXPECT_GT(std::abs(ls->eta - 4.0), std::abs(robust->eta - 4.0)) << ToString(model);
    EXPECT_LT(robust->inliers, robust->samples);
  }
}

// A declared affine map whose samples cannot separate eta from gamma is refused with a reason,
// never silently fitted without its shift; the scale model takes the same samples.
TEST(FitScale, NarrowDepthRangeRefusesAnAffineFitWithAReason) {
  std::mt19937_64 rng(3);
  const auto samples = Samples(DepthSpace::kDepth, 0.02, 0, 80, 81, 40, 1e-6, rng);
  ScaleFitOptions options;
  options.space = DepthSpace::kDepth;
  options.model = ScaleModel::kAffine;
  const auto affine = FitScale(samples, options);
  ASSERT_FALSE(affine);
  EXPECT_EQ(affine.error().status, Status::kInsufficientData);
  EXPECT_NE(affine.error().reason.find("separate eta from gamma"), std::string::npos)
      << affine.error().reason;
  options.model = ScaleModel::kScale;
  const auto scale = FitScale(samples, options);
  ASSERT_TRUE(scale);
  EXPECT_NEAR(scale->eta, 0.02, 1e-4);
}

TEST(FitScale, TooFewSamplesAndWrongSpaceAreResults) {
  std::mt19937_64 rng(4);
  const auto few = Samples(DepthSpace::kDepth, 1, 0, 40, 90, 5, 0, rng);
  const auto fit = FitScale(few);
  ASSERT_FALSE(fit);
  EXPECT_EQ(fit.error().status, Status::kInsufficientData);
  // A map that falls with inverse depth (a depth map fitted as disparity), under both models.
  for (ScaleModel model : {ScaleModel::kScale, ScaleModel::kAffine}) {
    ScaleFitOptions options;
    options.model = model;
    const auto depth_like = Samples(DepthSpace::kDepth, 0.01, 0, 40, 90, 30, 0, rng);
    const auto wrong = FitScale(depth_like, options);
    ASSERT_FALSE(wrong) << ToString(model);
    EXPECT_EQ(wrong.error().status, Status::kDegenerate);
  }
}

// Property: over many seeded shafts whose stretches each carry their own network error, the
// reported log_std covers the true error of log(eta) as a standard deviation should.
TEST(FitScale, LogStdCoversTheTrueErrorOfClusteredSamples) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> group_error(0, 0.03);
  int within_2_sigma = 0;
  const int trials = 400;
  for (int trial = 0; trial < trials; ++trial) {
    const int groups = 3 + trial % 6;
    std::vector<double> offsets(groups);
    for (double& o : offsets) o = group_error(rng);
    auto samples = ShaftSamples(DepthSpace::kInverseDepth, 2.0, 40, 80, 240, 0, 0.01, groups, rng);
    for (auto& s : samples) s.relative *= std::exp(offsets[s.group]);
    ScaleFitOptions options;
    options.min_log_std = 1e-4;  // measure the spread, not the floor
    const auto fit = FitScale(samples, options);
    ASSERT_TRUE(fit);
    within_2_sigma += std::abs(std::log(fit->eta / 2.0)) <= 2 * fit->log_std;
  }
  // 95 % for a Gaussian; the few-group t tails and the Huber weights cost some.
  EXPECT_GE(within_2_sigma, 0.88 * trials);
  EXPECT_LE(within_2_sigma, 0.995 * trials) << "log_std far too wide";
}

TEST(FitScale, ClusteredMeanStdIsTheStandardErrorOfTheGroupMeans) {
  // Two groups at -a and +a (equal weight): the mean's standard error is a.
  EXPECT_NEAR(ClusteredMeanStd({-0.1, -0.1, 0.1, 0.1}, {1, 1, 1, 1}, {0, 0, 1, 1}), 0.1, 1e-12);
  // Pixels of one group add no independent evidence: the result does not shrink with them.
  EXPECT_NEAR(ClusteredMeanStd({-0.1, -0.1, -0.1, 0.1}, {1, 1, 1, 3}, {0, 0, 0, 1}), 0.1, 1e-12);
  EXPECT_EQ(ClusteredMeanStd({0.3, -0.2}, {1, 1}, {5, 5}), 0);  // one group: nothing to measure
}

TEST(FitScale, OptionsValidateThemselves) {
  ScaleFitOptions options;
  options.min_samples = 1;
  EXPECT_THROW(options.Check(), InputError);
  options = {};
  options.huber_k = 0;
  EXPECT_THROW(FitScale({}, options), InputError);
  options = {};
  options.min_log_std = 0;
  EXPECT_THROW(options.Check(), InputError);
  EXPECT_EQ(ParseScaleModel("affine", "--scale-model"), ScaleModel::kAffine);
  EXPECT_THROW(ParseScaleModel("shift", "--scale-model"), InputError);
}

}  // namespace
}  // namespace endoscale
