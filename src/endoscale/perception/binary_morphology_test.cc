#include "endoscale/perception/binary_morphology.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

cv::Mat Disc(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

cv::Mat OpenCv(const cv::Mat& mask, int op, int radius) {
  cv::Mat out;
  cv::morphologyEx(mask, out, op, Disc(radius));
  return out;
}

// Sparse specks and filled rectangles, so that every operation has something to change.
cv::Mat RandomMask(std::mt19937& rng, int rows, int cols) {
  cv::Mat mask(rows, cols, CV_8U, cv::Scalar(0));
  std::uniform_int_distribution<int> pixel(0, 29);
  for (int v = 0; v < rows; ++v) {
    for (int u = 0; u < cols; ++u) mask.at<uint8_t>(v, u) = pixel(rng) == 0 ? 255 : 0;
  }
  for (int k = 0; k < 4; ++k) {
    const int u = static_cast<int>(rng() % cols), v = static_cast<int>(rng() % rows);
    cv::rectangle(mask, cv::Rect(u, v, 1 + rng() % 30, 1 + rng() % 30), cv::Scalar(255),
                  cv::FILLED);
  }
  return mask;
}

int Differences(const cv::Mat& a, const cv::Mat& b) { return cv::countNonZero(a != b); }

// Sizes on both sides of a word (64 pixels), narrower than one, and narrower than the disc.
TEST(BinaryMorphology, EqualsOpenCvPixelForPixel) {
  std::mt19937 rng(4);
  const cv::Size sizes[] = {{64, 40}, {127, 33}, {130, 70}, {17, 25}, {5, 9}, {640, 48}};
  for (const cv::Size size : sizes) {
    const cv::Mat mask = RandomMask(rng, size.height, size.width);
    for (int r : {0, 1, 2, 3, 6, 9}) {
      SCOPED_TRACE(testing::Message() << size << " radius " << r);
      EXPECT_EQ(Differences(DilateDisk(mask, r), OpenCv(mask, cv::MORPH_DILATE, r)), 0);
      EXPECT_EQ(Differences(ErodeDisk(mask, r), OpenCv(mask, cv::MORPH_ERODE, r)), 0);
      EXPECT_EQ(Differences(OpenDisk(mask, r), OpenCv(mask, cv::MORPH_OPEN, r)), 0);
      EXPECT_EQ(Differences(CloseDisk(mask, r), OpenCv(mask, cv::MORPH_CLOSE, r)), 0);
      cv::Mat in_place = mask.clone();
      OpenThenCloseDisk(in_place, r, r + 3);
      EXPECT_EQ(
          Differences(in_place, OpenCv(OpenCv(mask, cv::MORPH_OPEN, r), cv::MORPH_CLOSE, r + 3)),
          0);
    }
  }
}

// The image's outside is neutral: a full mask survives erosion, an empty one dilation.
TEST(BinaryMorphology, OutsideIsNeutral) {
  const cv::Mat full(50, 70, CV_8U, cv::Scalar(255)), empty(50, 70, CV_8U, cv::Scalar(0));
  EXPECT_EQ(cv::countNonZero(ErodeDisk(full, 6)), 50 * 70);
  EXPECT_EQ(cv::countNonZero(DilateDisk(empty, 6)), 0);
}

// Any non-zero value is set; the output is 255 / 0.
TEST(BinaryMorphology, NonZeroIsSet) {
  cv::Mat mask(20, 20, CV_8U, cv::Scalar(0));
  mask.at<uint8_t>(10, 10) = 1;
  mask.at<uint8_t>(3, 3) = 128;
  const cv::Mat out = DilateDisk(mask, 1);
  EXPECT_EQ(out.at<uint8_t>(10, 11), 255);
  EXPECT_EQ(out.at<uint8_t>(3, 2), 255);
  EXPECT_EQ(out.at<uint8_t>(0, 0), 0);
}

TEST(BinaryMorphology, BadInputIsAnInputError) {
  EXPECT_THROW(DilateDisk(cv::Mat(), 2), InputError);
  EXPECT_THROW(DilateDisk(cv::Mat(4, 4, CV_32F, cv::Scalar(0)), 2), InputError);
  EXPECT_THROW(CloseDisk(cv::Mat(4, 4, CV_8U, cv::Scalar(0)), -1), InputError);
  cv::Mat mask(4, 4, CV_8U, cv::Scalar(0));
  EXPECT_THROW(OpenThenCloseDisk(mask, 1, -2), InputError);
}

}  // namespace
}  // namespace endoscale
