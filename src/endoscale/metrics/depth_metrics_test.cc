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

// A tissue plane at 60-80 mm and a shaft band at 40 mm; the prediction is the truth up to a
// scale, the shaft's part put off it by a factor.
struct ShaftScene {
  cv::Mat gt, labels;
  ShaftScene() : gt(64, 80, CV_32F), labels(64, 80, CV_8U, cv::Scalar(0)) {
    for (int y = 0; y < gt.rows; ++y) {
      for (int x = 0; x < gt.cols; ++x) gt.at<float>(y, x) = 60.f + 20.f * x / gt.cols;
    }
    gt.rowRange(20, 30).setTo(40.f);
    labels.rowRange(20, 30).setTo(1);  // the shaft
    labels.rowRange(30, 33).setTo(2);  // the wrist: neither shaft nor tissue
  }
  cv::Mat Prediction(float scale, float shaft_factor) const {
    cv::Mat pred = gt * scale;
    pred.rowRange(20, 30) *= shaft_factor;
    pred.rowRange(30, 33) *= 3.f;  // not counted either way
    return pred;
  }
};

TEST(ShaftToTissueLogBias, IsZeroForAProportionalMapAndTheShaftsFactorOtherwise) {
  const ShaftScene scene;
  EXPECT_NEAR(*ShaftToTissueLogBias(scene.Prediction(0.02f, 1.f), scene.gt, scene.labels), 0, 1e-6);
  // The map sees the shaft 10 % farther than it is, against its tissue: a scale fitted on the
  // shaft is 1 / 1.1 of the tissue's.
  EXPECT_NEAR(*ShaftToTissueLogBias(scene.Prediction(0.02f, 1.1f), scene.gt, scene.labels),
              std::log(1 / 1.1), 1e-6);
  EXPECT_NEAR(*ShaftToTissueLogBias(scene.Prediction(3.f, 0.95f), scene.gt, scene.labels),
              std::log(1 / 0.95), 1e-6);
}

TEST(ShaftToTissueLogBias, CountsTheShaftAsThePipelineSamplesIt) {
  // The map blurs the silhouette: 3 rows on each side of the shaft read the tissue behind it
  // (the truth steps there, a network's map does not). On this 10-row shaft that is 60 % of its
  // pixels, and the median takes their value; eroded by 2 px, as the scale fit's samples are,
  // a third of what is left is blurred and the median holds.
  const ShaftScene scene;
  cv::Mat pred = scene.Prediction(1, 1);
  for (int row : {20, 21, 22, 27, 28, 29}) pred.row(row).setTo(70.f);
  EXPECT_NEAR(*ShaftToTissueLogBias(pred, scene.gt, scene.labels), 0, 1e-6);
  EXPECT_LT(*ShaftToTissueLogBias(pred, scene.gt, scene.labels, 150, 50, 0), -0.1);
}

TEST(ShaftToTissueLogBias, NeedsPixelsOfBothAndMatchingInputs) {
  const ShaftScene scene;
  cv::Mat no_shaft = scene.labels.clone();
  no_shaft.setTo(0, scene.labels == 1);
  EXPECT_FALSE(ShaftToTissueLogBias(scene.Prediction(1, 1), scene.gt, no_shaft).has_value());
  // Shaft pixels beyond max_depth_mm are not counted.
  EXPECT_FALSE(
      ShaftToTissueLogBias(scene.Prediction(1, 1), scene.gt, scene.labels, 39).has_value());
  EXPECT_THROW(ShaftToTissueLogBias(scene.Prediction(1, 1), scene.gt, cv::Mat(64, 80, CV_32F)),
               InputError);
  EXPECT_THROW(ShaftToTissueLogBias(scene.Prediction(1, 1), scene.gt, scene.labels.rowRange(0, 8)),
               InputError);
}

}  // namespace
}  // namespace endoscale
