#include "endoscale/geometry/shaft_depth_profile.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

// Samples along a shaft whose surface runs from true depth z0 to z1 (mm) while the pose puts
// it from p0 to p1, the map D = eta f(z_true) with a multiplicative noise.
std::vector<ScaleSample> AlongShaft(double z0, double z1, double p0, double p1, DepthSpace space,
                                    double eta, double noise, int n, int instrument,
                                    uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0, noise);
  std::vector<ScaleSample> out;
  for (int i = 0; i < n; ++i) {
    const double t = (i + 0.5) / n;
    const double z = z0 + t * (z1 - z0);
    const double f = space == DepthSpace::kDepth ? z : 1 / z;
    out.push_back({eta * f * std::exp(gauss(rng)), p0 + t * (p1 - p0), 1.0, instrument, 0});
  }
  return out;
}

TEST(ShaftDepthProfile, AgreesWithARightPoseInEitherSpaceAtAnyScale) {
  for (DepthSpace space : {DepthSpace::kDepth, DepthSpace::kInverseDepth}) {
    for (double eta : {1e-3, 1.0, 370.0}) {
      const auto samples = AlongShaft(40, 75, 40, 75, space, eta, 0.02, 200, 0, 7);
      const auto profile = CompareShaftDepthProfile(samples, 0, space);
      ASSERT_TRUE(profile) << profile.error().reason;
      EXPECT_EQ(profile->samples, 200);
      EXPECT_NEAR(profile->pose_log_change, std::log(66.25 / 48.75), 0.01);
      EXPECT_NEAR(profile->disagreement(), 0, 0.02) << "eta " << eta;
    }
  }
}

// A pose tilted away from the truth: the truth runs 50 -> 70 mm, the pose 50 -> 110 mm. The
// halves' medians lie at a quarter and three quarters of the shaft.
TEST(ShaftDepthProfile, MeasuresATiltedPoseAsTheDifferenceOfTheHalvesLogDepths) {
  const auto samples = AlongShaft(50, 70, 50, 110, DepthSpace::kInverseDepth, 5, 0, 400, 2, 1);
  const auto profile = CompareShaftDepthProfile(samples, 2, DepthSpace::kInverseDepth);
  ASSERT_TRUE(profile);
  EXPECT_NEAR(profile->pose_log_change, std::log(95.0 / 65.0), 1e-3);
  EXPECT_NEAR(profile->network_log_change, std::log(65.0 / 55.0), 1e-3);
  EXPECT_LT(profile->disagreement(), -0.2);
}

TEST(ShaftDepthProfile, UsesOnlyTheInstrumentsOwnValidSamples) {
  auto samples = AlongShaft(50, 70, 50, 70, DepthSpace::kDepth, 2, 0, 40, 0, 1);
  const auto other = AlongShaft(50, 70, 200, 20, DepthSpace::kDepth, 2, 0, 40, 1, 2);
  samples.insert(samples.end(), other.begin(), other.end());
  samples.push_back({-1, 60, 1, 0, 0});            // D <= 0
  samples.push_back({std::nan(""), 60, 1, 0, 0});  // D not finite
  samples.push_back({1, 0, 1, 0, 0});              // no depth
  samples.push_back({1, INFINITY, 1, 0, 0});       // depth not finite
  const auto profile = CompareShaftDepthProfile(samples, 0, DepthSpace::kDepth);
  ASSERT_TRUE(profile);
  EXPECT_EQ(profile->samples, 40);
  EXPECT_NEAR(profile->disagreement(), 0, 1e-9);
}

TEST(ShaftDepthProfile, TooFewSamplesOnEitherHalfIsInsufficientData) {
  const auto samples = AlongShaft(50, 70, 50, 70, DepthSpace::kDepth, 2, 0, 15, 0, 1);
  const auto profile = CompareShaftDepthProfile(samples, 0, DepthSpace::kDepth);
  ASSERT_FALSE(profile);
  EXPECT_EQ(profile.error().status, Status::kInsufficientData);
  EXPECT_NE(profile.error().reason.find("15 samples"), std::string::npos);
  EXPECT_FALSE(CompareShaftDepthProfile(samples, 3, DepthSpace::kDepth));  // no such instrument
  ShaftDepthProfileOptions fewer;
  fewer.min_samples_per_half = 7;
  EXPECT_TRUE(CompareShaftDepthProfile(samples, 0, DepthSpace::kDepth, fewer));
  fewer.min_samples_per_half = 0;
  EXPECT_THROW(CompareShaftDepthProfile(samples, 0, DepthSpace::kDepth, fewer), InputError);
}

}  // namespace
}  // namespace endoscale
