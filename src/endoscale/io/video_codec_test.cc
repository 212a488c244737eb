#include "endoscale/io/video_codec.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/core/scratch_dir_for_tests.h"

namespace endoscale {
namespace {

// Smooth colour gradients with a moving disc and fine noise: what a codec smooths and blocks.
std::vector<cv::Mat> MovingScene(int frames) {
  std::vector<cv::Mat> out;
  cv::RNG rng(3);
  for (int f = 0; f < frames; ++f) {
    cv::Mat image(128, 160, CV_8UC3);
    for (int v = 0; v < image.rows; ++v) {
      for (int u = 0; u < image.cols; ++u) image.at<cv::Vec3b>(v, u) = cv::Vec3b(u, v, 128);
    }
    cv::circle(image, cv::Point(40 + 4 * f, 64), 20, cv::Scalar(20, 200, 240), cv::FILLED);
    cv::Mat noise(image.size(), CV_8UC3);
    rng.fill(noise, cv::RNG::UNIFORM, 0, 24);
    image += noise;
    out.push_back(image);
  }
  return out;
}

TEST(ThroughH264, GivesEveryFrameBackChangedButClose) {
  const std::vector<cv::Mat> original = MovingScene(8);
  std::vector<cv::Mat> frames = original;
  const std::string scratch =
      testing::ScratchFile("endoscale_video_codec_test", "frames.mp4").string();
  ThroughH264(frames, scratch);
  ASSERT_EQ(frames.size(), original.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    ASSERT_EQ(frames[i].size(), original[i].size());
    ASSERT_EQ(frames[i].type(), CV_8UC3);
    EXPECT_GT(cv::norm(frames[i], original[i], cv::NORM_L1), 0) << i;  // lossy
    EXPECT_GT(cv::PSNR(frames[i], original[i]), 25) << i;              // but the same scene
  }
  EXPECT_FALSE(std::filesystem::exists(scratch));
}

TEST(ThroughH264, FramesOfDifferentSizesAreAnInputError) {
  std::vector<cv::Mat> frames = MovingScene(2);
  cv::resize(frames[1], frames[1], cv::Size(96, 80));
  EXPECT_THROW(ThroughH264(frames, "/tmp/endoscale_video_codec_sizes.mp4"), InputError);
}

TEST(ThroughJpeg, LowerQualityLosesMore) {
  cv::Mat image(128, 160, CV_8UC3);  // a smooth random texture
  cv::RNG(5).fill(image, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.5);
  const double high = cv::PSNR(ThroughJpeg(image, 90), image);
  const double low = cv::PSNR(ThroughJpeg(image, 15), image);
  EXPECT_GT(high, low + 3);
  EXPECT_THROW(ThroughJpeg(image, 0), InputError);
}

}  // namespace
}  // namespace endoscale
