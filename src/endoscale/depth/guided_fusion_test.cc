#include "endoscale/depth/guided_fusion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

// A disparity-like map with detail: a smooth ramp plus two raised rectangles (an instrument's
// silhouette has such steps).
cv::Mat TrueMap(cv::Size size) {
  cv::Mat m(size, CV_32F);
  for (int v = 0; v < size.height; ++v) {
    for (int u = 0; u < size.width; ++u) {
      float d = 0.2f + 0.1f * u / size.width + 0.05f * v / size.height;
      if (u > size.width / 4 && u < size.width / 2 && v > size.height / 3) d += 0.1f;
      if (u > 2 * size.width / 3 && v < size.height / 2) d += 0.06f;
      m.at<float>(v, u) = d;
    }
  }
  return m;
}

// A low-resolution pass: the right levels, edges lost to the coarse grid.
cv::Mat LowPass(const cv::Mat& truth, cv::Size low_size) {
  cv::Mat low;
  cv::resize(truth, low, low_size, 0, 0, cv::INTER_AREA);
  cv::GaussianBlur(low, low, cv::Size(0, 0), 2.0);
  return low;
}

double Rmse(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat resized = a;
  if (a.size() != b.size()) cv::resize(a, resized, b.size(), 0, 0, cv::INTER_LINEAR);
  return cv::norm(resized, b, cv::NORM_L2) / std::sqrt(static_cast<double>(b.total()));
}

TEST(GuidedFusion, HighGuidingLowKeepsHighEdgesAndLowLevels) {
  const cv::Size high_size(480, 384), low_size(320, 256);
  const cv::Mat truth = TrueMap(high_size);
  const cv::Mat low = LowPass(truth, low_size);
  // High resolution: sharp, but with a low-frequency error across the image (a network run far
  // from its training size loses global consistency).
  cv::Mat high = truth.clone();
  for (int v = 0; v < high.rows; ++v) {
    for (int u = 0; u < high.cols; ++u) {
      high.at<float>(v, u) *=
          1.f + 0.15f * std::sin(2 * CV_PI * u / high.cols) * std::cos(2 * CV_PI * v / high.rows);
    }
  }
  GuidedFusionOptions options;
  options.guide = FusionGuide::kHighGuidesLow;
  const cv::Mat fused = FuseMultiResolution(low, high, options);
  EXPECT_EQ(fused.size(), high_size);
  const double e_low = Rmse(low, truth), e_high = Rmse(high, truth), e_fused = Rmse(fused, truth);
  EXPECT_LT(e_fused, 0.8 * e_low) << e_low << " " << e_high << " " << e_fused;
  EXPECT_LT(e_fused, 0.8 * e_high) << e_low << " " << e_high << " " << e_fused;
}

TEST(GuidedFusion, LowGuidingHighRemovesHighResolutionNoise) {
  const cv::Size high_size(480, 384), low_size(320, 256);
  const cv::Mat truth = TrueMap(high_size);
  const cv::Mat low = LowPass(truth, low_size);
  cv::Mat noise(high_size, CV_32F);
  cv::RNG rng(11);
  rng.fill(noise, cv::RNG::NORMAL, 0, 0.02);
  const cv::Mat high = truth + noise;
  const cv::Mat fused = FuseMultiResolution(low, high, {});  // the paper's direction
  const double e_high = Rmse(high, truth), e_fused = Rmse(fused, truth);
  EXPECT_LT(e_fused, 0.5 * e_high) << e_high << " " << e_fused;
  // In a flat region the output follows the smooth guide: its noise is mostly gone.
  const cv::Rect flat(10, 10, 60, 60);
  cv::Scalar m_fused, s_fused, m_high, s_high;
  cv::meanStdDev(fused(flat) - truth(flat), m_fused, s_fused);
  cv::meanStdDev(high(flat) - truth(flat), m_high, s_high);
  EXPECT_LT(s_fused[0], 0.3 * s_high[0]);
}

TEST(GuidedFusion, KeepsTheFilteredMapsUnitsAndHonoursOutputSize) {
  const cv::Mat truth = TrueMap({480, 384});
  const cv::Mat low = LowPass(truth, {320, 256}) * 7.0;  // another network's scale
  GuidedFusionOptions options;
  options.output_size = cv::Size(640, 512);
  const cv::Mat fused = FuseMultiResolution(low, truth, options);
  EXPECT_EQ(fused.size(), cv::Size(640, 512));
  EXPECT_NEAR(cv::mean(fused)[0], cv::mean(truth)[0], 0.01 * cv::mean(truth)[0]);
}

TEST(GuidedFusion, RejectsBadInputAndOptions) {
  const cv::Mat ok(64, 64, CV_32F, cv::Scalar(1));
  EXPECT_THROW(FuseMultiResolution(cv::Mat(), ok), InputError);
  EXPECT_THROW(FuseMultiResolution(cv::Mat(64, 64, CV_8U, cv::Scalar(1)), ok), InputError);
  EXPECT_THROW(FuseMultiResolution(ok, cv::Mat(64, 64, CV_32F, cv::Scalar(0))), InputError);
  GuidedFusionOptions bad;
  bad.radius = 0;
  EXPECT_THROW(FuseMultiResolution(ok, ok, bad), InputError);
  bad = {};
  bad.eps = -1;
  EXPECT_THROW(bad.Check(), InputError);
}

}  // namespace
}  // namespace endoscale
