#include "endoscale/run/frame_outputs.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "endoscale/synth/analytic_scene.h"

namespace endoscale {
namespace {

std::string TextChunk(const std::vector<uchar>& png, const std::string& keyword) {
  const std::string bytes(png.begin(), png.end());
  const size_t at = bytes.find("tEXt" + keyword + std::string(1, '\0'));
  if (at == std::string::npos) return "";
  const uint32_t length = (uint32_t(png[at - 4]) << 24) | (uint32_t(png[at - 3]) << 16) |
                          (uint32_t(png[at - 2]) << 8) | uint32_t(png[at - 1]);
  return bytes.substr(at + 4 + keyword.size() + 1, length - keyword.size() - 1);
}

TEST(FrameOutputs, DepthPngHasALegendStripAndItsRangeInTextChunks) {
  cv::Mat depth(120, 160, CV_32F);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) depth.at<float>(v, u) = 40.f + u * 0.5f;
  depth(cv::Rect(0, 0, 10, 10)).setTo(0);  // unknown
  const std::vector<uchar> png = DepthPngWithLegend(depth);
  const cv::Mat decoded = cv::imdecode(png, cv::IMREAD_COLOR);
  ASSERT_FALSE(decoded.empty());
  EXPECT_EQ(decoded.cols, 160);
  EXPECT_GT(decoded.rows, 120);  // the legend below the depth's rows
  const auto [near_mm, far_mm] = DepthColorRange(depth);
  EXPECT_NEAR(std::stod(TextChunk(png, "endoscale:near_mm")), near_mm, 1e-3);
  EXPECT_NEAR(std::stod(TextChunk(png, "endoscale:far_mm")), far_mm, 1e-3);
  EXPECT_EQ(TextChunk(png, "endoscale:unit"), "mm");
  EXPECT_EQ(TextChunk(png, "endoscale:rows_of_depth"), "120");
  EXPECT_EQ(decoded.at<cv::Vec3b>(2, 2), cv::Vec3b(0, 0, 0));  // unknown is black
  EXPECT_NEAR(near_mm, 40 + 0.5 * 0.02 * 159, 2);
}

TEST(FrameOutputs, AnEmptyDepthMapStillGivesALegend) {
  const std::vector<uchar> png = DepthPngWithLegend(cv::Mat::zeros(64, 80, CV_32F));
  EXPECT_FALSE(cv::imdecode(png, cv::IMREAD_COLOR).empty());
  EXPECT_EQ(TextChunk(png, "endoscale:far_mm"), "0.000");
}

// At 320 px a long caption wraps instead of running off the image; instruments are labelled.
TEST(FrameOutputs, OverlayWrapsItsCaptionAndLabelsInstruments) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1000003);
  const RenderedFrame frame = RenderAnalyticScene(scene);
  const PoseEstimate poses = EstimateInstrumentPoses(frame.labels, scene.camera);
  cv::Mat small;
  cv::resize(frame.image, small, cv::Size(320, 256), 0, 0, cv::INTER_AREA);
  const Camera small_camera = scene.camera.Resized(320, 256);
  const PoseEstimate none;
  const cv::Mat one_line = DrawOverlay(small, none, small_camera, "000000 scale");
  const cv::Mat wrapped = DrawOverlay(
      small, none, small_camera,
      "000000  scale this_frame  eta 37.12 +-2.0%  a caption long enough to need three lines "
      "at this width, which the header wraps at spaces");
  ASSERT_EQ(one_line.size(), small.size());
  // The wrapped header writes further down the image than the one-line one.
  const auto changed_rows = [&](const cv::Mat& drawn) {
    cv::Mat diff;
    cv::absdiff(drawn, small, diff);
    int last = 0;
    for (int v = 0; v < 120; ++v) {
      if (cv::countNonZero(diff.row(v).reshape(1)) > 0) last = v;
    }
    return last;
  };
  EXPECT_GT(changed_rows(wrapped), changed_rows(one_line) + 10);
  // Each solved instrument gets its label by the tip: "#0 ok 64 mm".
  ASSERT_FALSE(poses.instruments.empty());
  const InstrumentPose& p = poses.instruments.front();
  ASSERT_TRUE(p.tip_px && p.status == Status::kOk);
  const cv::Mat labelled = DrawOverlay(frame.image, poses, scene.camera, "");
  cv::Mat unlabelled = DrawOverlay(frame.image, none, scene.camera, "");
  const cv::Rect near_tip(std::clamp(int(p.tip_px->x()) - 20, 0, 440),
                          std::clamp(int(p.tip_px->y()) - 40, 0, 452), 200, 60);
  // The label is the only white drawn (edges green, axis yellow, tip red).
  const auto white = [&](const cv::Mat& m) {
    cv::Mat is_white;
    cv::inRange(m(near_tip), cv::Scalar(230, 230, 230), cv::Scalar(255, 255, 255), is_white);
    return cv::countNonZero(is_white);
  };
  EXPECT_GT(white(labelled), white(unlabelled) + 15);
}

}  // namespace
}  // namespace endoscale
