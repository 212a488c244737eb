#include "endoscale/perception/field_stop.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

// A textured scene (dark tissue pockets included) seen through a circle of radius r, on a
// black frame with sensor noise; seeded.
cv::Mat Scene(double radius_fraction, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat image(256, 320, CV_8UC3);
  rng.fill(image, cv::RNG::UNIFORM, cv::Scalar(40, 50, 90), cv::Scalar(120, 140, 230));
  cv::GaussianBlur(image, image, cv::Size(9, 9), 3);
  cv::circle(image, cv::Point(170, 120), 18, cv::Scalar(5, 5, 5), cv::FILLED);  // a dark pocket
  if (radius_fraction > 0) {
    cv::Mat stop = cv::Mat::zeros(image.size(), CV_8U);
    cv::circle(stop, cv::Point(160, 128), static_cast<int>(radius_fraction * 204), 255, cv::FILLED);
    image.setTo(cv::Scalar(0, 0, 0), stop == 0);
  }
  cv::Mat noise(image.size(), CV_8UC3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 6);
  return image + noise;
}

double Iou(const cv::Mat& a, const cv::Mat& b) {
  return cv::countNonZero(a & b) / static_cast<double>(cv::countNonZero(a | b));
}

TEST(FieldStop, FindsTheLitCircleAndKeepsDarkTissueInside) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const cv::Mat image = Scene(0.8, seed);
    const FieldStop stop = DetectFieldStop(image);
    ASSERT_TRUE(stop.found) << stop.note;
    cv::Mat truth = cv::Mat::zeros(image.size(), CV_8U);
    cv::circle(truth, cv::Point(160, 128), static_cast<int>(0.8 * 204), 255, cv::FILLED);
    EXPECT_GT(Iou(stop.inside, truth), 0.98);
    EXPECT_EQ(stop.inside.at<uint8_t>(120, 170), 255) << "the dark pocket is inside";
    EXPECT_EQ(stop.inside.at<uint8_t>(0, 0), 0);
  }
}

// No field stop, or dark tissue at one side or in one corner: every pixel stays inside.
TEST(FieldStop, DarkTissueAtTheBorderIsNoFieldStop) {
  cv::Mat image = Scene(0, 4);
  FieldStop stop = DetectFieldStop(image);
  EXPECT_FALSE(stop.found);
  EXPECT_EQ(cv::countNonZero(stop.inside), static_cast<int>(image.total()));
  cv::rectangle(image, cv::Rect(0, 0, 60, 256), cv::Scalar(3, 3, 3), cv::FILLED);  // left band
  stop = DetectFieldStop(image);
  EXPECT_FALSE(stop.found) << stop.note;
  image = Scene(0, 5);
  cv::circle(image, cv::Point(0, 0), 80, cv::Scalar(3, 3, 3), cv::FILLED);  // one dark corner
  EXPECT_FALSE(DetectFieldStop(image).found);
  // A ragged dark frame reaching all corners but not convex.
  image = Scene(0, 6);
  for (int x = 0; x < 320; x += 40) {
    cv::rectangle(image, cv::Rect(x, 0, 20, 100), cv::Scalar(0, 0, 0), cv::FILLED);
  }
  cv::rectangle(image, cv::Rect(0, 200, 320, 56), cv::Scalar(0, 0, 0), cv::FILLED);
  cv::rectangle(image, cv::Rect(300, 0, 20, 256), cv::Scalar(0, 0, 0), cv::FILLED);
  EXPECT_FALSE(DetectFieldStop(image).found);
}

TEST(FieldStop, DisabledOrBadInput) {
  FieldStopOptions options;
  options.enabled = false;
  EXPECT_FALSE(DetectFieldStop(Scene(0.8, 1), options).found);
  EXPECT_THROW(DetectFieldStop(cv::Mat(4, 4, CV_8U)), InputError);
  options = {};
  options.dark_level = 0;
  EXPECT_THROW(options.Check(), InputError);
}

}  // namespace
}  // namespace endoscale
