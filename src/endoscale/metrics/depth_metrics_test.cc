#include "endoscale/metrics/depth_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

TEST(DepthMetrics, HandComputedValues) {
  // gt 10, 20, 40; pred 11, 18, 40; one pixel beyond max depth, one unknown prediction.
  const std::vector<float> gt = {10, 20, 40, 200, 30};
  const std::vector<float> pred = {11, 18, 40, 5, 0};
  const auto m = ComputeDepthMetrics(pred, gt);
  ASSERT_TRUE(m);
  EXPECT_EQ(m->counted, 3);
  EXPECT_EQ(m->unknown, 1);
  EXPECT_NEAR(m->abs_rel, (0.1 + 0.1 + 0) / 3, 1e-12);
  EXPECT_NEAR(m->sq_rel, (1.0 / 10 + 4.0 / 20) / 3, 1e-12);
  EXPECT_NEAR(m->rmse, std::sqrt((1.0 + 4.0) / 3), 1e-12);
  EXPECT_NEAR(m->mae, 1.0, 1e-12);
  EXPECT_NEAR(m->rmse_log, std::sqrt((std::pow(std::log(1.1), 2) + std::pow(std::log(0.9), 2)) / 3),
              1e-9);
  EXPECT_DOUBLE_EQ(m->a1, 1.0);
  EXPECT_DOUBLE_EQ(m->ratio, 1.0);
}

TEST(DepthMetrics, MedianScalingRemovesAGlobalScale) {
  cv::Mat gt(8, 8, CV_32F), pred(8, 8, CV_32F);
  cv::randu(gt, 20, 120);
  pred = gt * 0.1;
  DepthMetricsOptions options;
  options.median_scaling = true;
  const auto scaled = ComputeDepthMetrics(pred, gt, options);
  ASSERT_TRUE(scaled);
  EXPECT_NEAR(scaled->ratio, 10, 1e-4);
  EXPECT_NEAR(scaled->abs_rel, 0, 1e-6);
  const auto metric = ComputeDepthMetrics(pred, gt);
  EXPECT_NEAR(metric->abs_rel, 0.9, 1e-6);
  EXPECT_DOUBLE_EQ(metric->a3, 0);
}

TEST(DepthMetrics, NothingToCountIsAResultAndBadInputThrows) {
  EXPECT_FALSE(ComputeDepthMetrics(std::vector<float>{0, 0}, std::vector<float>{0, 500}));
  EXPECT_THROW(ComputeDepthMetrics(cv::Mat(2, 2, CV_32F), cv::Mat(3, 2, CV_32F)), InputError);
  EXPECT_THROW(ComputeDepthMetrics(cv::Mat(2, 2, CV_8U), cv::Mat(2, 2, CV_32F)), InputError);
}

}  // namespace
}  // namespace endoscale
