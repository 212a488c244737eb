#include "endoscale/perception/instrument_mask.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/perception/components.h"

namespace endoscale {
namespace {

TEST(InterpretMask, PartLabelsBinaryAndErrors) {
  cv::Mat parts = cv::Mat::zeros(20, 20, CV_8U);
  parts(cv::Rect(2, 2, 5, 5)) = 1;
  parts(cv::Rect(8, 2, 3, 3)) = 2;
  EXPECT_EQ(InterpretMask(parts, "m").kind, MaskKind::kPartLabels);

  cv::Mat binary = cv::Mat::zeros(20, 20, CV_8U);
  binary(cv::Rect(2, 2, 5, 5)) = 255;
  const LabelMask b = InterpretMask(binary, "m");
  EXPECT_EQ(b.kind, MaskKind::kBinary);
  EXPECT_EQ(cv::countNonZero(b.labels == 1), 25);

  cv::Mat zero_one = binary / 255;
  EXPECT_EQ(InterpretMask(zero_one, "m").kind, MaskKind::kBinary);

  cv::Mat bad = binary.clone();
  bad.at<uint8_t>(0, 0) = 77;
  try {
    InterpretMask(bad, "frame.mask.png");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(std::string(e.what()), ::testing::HasSubstr("frame.mask.png"));
    EXPECT_THAT(std::string(e.what()), ::testing::HasSubstr("77"));
  }
  EXPECT_THROW(InterpretMask(cv::Mat(), "m"), InputError);
  EXPECT_THROW(InterpretMask(cv::Mat::zeros(4, 4, CV_16U), "m"), InputError);
}

TEST(SplitInstruments, ComponentsLargestFirstSmallOnesDropped) {
  cv::Mat labels = cv::Mat::zeros(100, 100, CV_8U);
  labels(cv::Rect(0, 10, 60, 10)) = 1;  // 600 px shaft
  labels(cv::Rect(60, 12, 8, 6)) = 2;   // its wrist
  labels(cv::Rect(0, 50, 40, 8)) = 1;   // 320 px shaft
  labels(cv::Rect(80, 80, 3, 3)) = 1;   // speck
  const auto parts = SplitInstruments({labels, MaskKind::kPartLabels}, 50, 3);
  ASSERT_EQ(parts.size(), 2u);
  EXPECT_EQ(parts[0].shaft_area, 600);
  EXPECT_EQ(cv::countNonZero(parts[0].tool), 648);
  EXPECT_EQ(parts[1].shaft_area, 320);
  EXPECT_EQ(SplitInstruments({labels, MaskKind::kPartLabels}, 50, 1).size(), 1u);
  EXPECT_TRUE(SplitInstruments({cv::Mat::zeros(10, 10, CV_8U), MaskKind::kBinary}, 1, 3).empty());
}

TEST(ComponentAreas, CountsEveryLabelAcrossRuns) {
  cv::Mat mask = cv::Mat::zeros(20, 30, CV_8U);
  mask(cv::Rect(2, 2, 5, 4)) = 255;    // 20 px
  mask(cv::Rect(20, 10, 7, 9)) = 255;  // 63 px
  cv::Mat labels;
  const int n = cv::connectedComponents(mask, labels, 8, CV_32S);
  const std::vector<int> area = ComponentAreas(labels, n);
  ASSERT_EQ(area.size(), 3u);
  EXPECT_EQ(area[0], 600 - 83);
  EXPECT_EQ(std::min(area[1], area[2]), 20);
  EXPECT_EQ(std::max(area[1], area[2]), 63);
}

TEST(SplitInstruments, ToolsWhoseWristsTouchAreSplitByTheirShafts) {
  cv::Mat labels = cv::Mat::zeros(100, 120, CV_8U);
  labels(cv::Rect(0, 10, 50, 10)) = 1;   // left shaft, 500 px
  labels(cv::Rect(50, 8, 10, 14)) = 2;   // its wrist
  labels(cv::Rect(70, 10, 50, 10)) = 1;  // right shaft, 500 px
  labels(cv::Rect(60, 8, 10, 14)) = 3;   // its jaws, touching the left wrist
  const auto parts = SplitInstruments({labels, MaskKind::kPartLabels}, 50, 3);
  ASSERT_EQ(parts.size(), 2u);
  for (const InstrumentMask& p : parts) {
    EXPECT_EQ(p.shaft_area, 500);
    EXPECT_EQ(cv::countNonZero(p.tool), 500 + 140);  // its shaft and the parts nearest to it
  }
  // In a binary mask the wrist and jaws between them are thicker than the shafts: nothing
  // tells the two apart, one region.
  EXPECT_EQ(SplitInstruments({cv::Mat((labels > 0) / 255), MaskKind::kBinary}, 50, 3).size(), 1u);
}

// Binary masks: two shafts from the image's borders held together by thin jaws are split at
// the jaws, each pixel going to the nearer shaft; one shaft with thin jaws stays one tool.
TEST(SplitInstruments, BinaryToolsTouchingByThinJawsAreSplitByTheirThickParts) {
  cv::Mat binary = cv::Mat::zeros(100, 120, CV_8U);
  binary(cv::Rect(0, 40, 50, 16)) = 1;   // left shaft from the border, 800 px
  binary(cv::Rect(70, 40, 50, 16)) = 1;  // right shaft from the border
  binary(cv::Rect(50, 46, 20, 4)) = 1;   // jaws, touching in the middle
  const auto parts = SplitInstruments({binary, MaskKind::kBinary}, 150, 3);
  ASSERT_EQ(parts.size(), 2u);
  for (const InstrumentMask& p : parts) {
    EXPECT_EQ(p.kind, MaskKind::kBinary);
    EXPECT_EQ(cv::countNonZero(p.tool), 800 + 40);      // its shaft and the nearer half of the jaws
    EXPECT_EQ(cv::countNonZero(p.shaft != p.tool), 0);  // binary: every pixel is "shaft"
  }
  EXPECT_EQ(cv::countNonZero(parts[0].tool & parts[1].tool), 0);
  EXPECT_EQ(cv::countNonZero(parts[0].tool) + cv::countNonZero(parts[1].tool), 1680);

  cv::Mat one = cv::Mat::zeros(100, 120, CV_8U);
  one(cv::Rect(0, 40, 60, 16)) = 1;   // a shaft from the border
  one(cv::Rect(60, 46, 30, 4)) = 1;   // thin jaws
  one(cv::Rect(90, 38, 16, 20)) = 1;  // a thick blob beyond them, inside the image
  EXPECT_EQ(SplitInstruments({one, MaskKind::kBinary}, 150, 3).size(), 1u);
}

}  // namespace
}  // namespace endoscale
