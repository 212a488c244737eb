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

TEST(Files, DigestsChangeWithContentAndNamesAndAreStable) {
  const auto dir = std::filesystem::temp_directory_path() / "endoscale_digest_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir / "model");
  std::ofstream(dir / "model" / "a.pth") << "weights";
  std::ofstream(dir / "model" / "b.pth") << "more";
  const std::string folder = FileDigest((dir / "model").string());
  EXPECT_EQ(folder.rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(folder.size(), 8u + 16u);
  EXPECT_EQ(FileDigest((dir / "model").string()), folder);
  // FNV-1a 64 of "weights" (offset 14695981039346656037, prime 1099511628211), computed in
  // Python.
  EXPECT_EQ(FileDigest((dir / "model" / "a.pth").string()), "fnv1a64:b1494b6ef08a411e");
  std::ofstream(dir / "model" / "b.pth") << "More";
  EXPECT_NE(FileDigest((dir / "model").string()), folder);
  EXPECT_THROW(FileDigest((dir / "missing").string()), InputError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace endoscale
