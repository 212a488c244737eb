#include "endoscale/io/files.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

TEST(Files, AtomicWritesLeaveNoTemporaryAndRoundTripFloatTiff) {
  const auto dir = std::filesystem::temp_directory_path() / "endoscale_io_test";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "d.tiff").string();
  cv::Mat depth(4, 5, CV_32F, cv::Scalar(42.25f));
  WriteImageAtomic(path, depth);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  const cv::Mat back = ReadImageFile(path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(back.type(), CV_32F);
  EXPECT_EQ(back.at<float>(3, 4), 42.25f);
  WriteFileAtomic((dir / "t.json").string(), "{}\n");
  EXPECT_THROW(ReadImageFile((dir / "missing.png").string(), cv::IMREAD_COLOR), InputError);
  EXPECT_THROW(ReadImageFile((dir / "t.json").string(), cv::IMREAD_COLOR), InputError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace endoscale
