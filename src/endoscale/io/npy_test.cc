#include "endoscale/io/npy.h"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/core.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

TEST(Npy, RoundTripsTwoAndThreeDimensionalArrays) {
  const std::string path = ::testing::TempDir() + "/a.npy";
  cv::Mat m(3, 5, CV_32F);
  cv::randu(m, -1, 1);
  WriteNpy(path, m);
  const NpyArray a = ReadNpy(path);
  EXPECT_EQ(a.shape, (std::vector<int64_t>{3, 5}));
  EXPECT_EQ(cv::norm(NpyToMat(a, path), m, cv::NORM_INF), 0);

  cv::Mat two(4, 2, CV_32FC2, cv::Scalar(1.5, -2));
  WriteNpy(path, two);
  const NpyArray b = ReadNpy(path);
  EXPECT_EQ(b.shape, (std::vector<int64_t>{2, 4, 2}));
  EXPECT_FLOAT_EQ(b.data[0], 1.5f);
  EXPECT_FLOAT_EQ(b.data[8], -2.f);  // second plane
}

TEST(Npy, HeaderIsAlignedAsNumpyRequires) {
  const std::string path = ::testing::TempDir() + "/b.npy";
  const float v[3] = {1, 2, 3};
  WriteNpy(path, {3}, v);
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  const size_t header_len = static_cast<uint8_t>(bytes[8]) | (static_cast<uint8_t>(bytes[9]) << 8);
  EXPECT_EQ((10 + header_len) % 64, 0u);
  EXPECT_NE(bytes.find("'shape': (3,)"), std::string::npos);
  EXPECT_EQ(bytes.size(), 10 + header_len + 12);
}

TEST(Npy, RejectsBadFiles) {
  const std::string path = ::testing::TempDir() + "/bad.npy";
  EXPECT_THROW(ReadNpy("/nonexistent.npy"), InputError);
  std::ofstream(path) << "hello";
  EXPECT_THROW(ReadNpy(path), InputError);
  const float v[4] = {1, 2, 3, 4};
  WriteNpy(path, {4}, v);
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::ofstream(path, std::ios::binary) << bytes.substr(0, bytes.size() - 4);
  EXPECT_THROW(ReadNpy(path), InputError);
  std::string fortran = bytes;
  fortran.replace(fortran.find("False"), 5, "True ");
  std::ofstream(path, std::ios::binary) << fortran;
  EXPECT_THROW(ReadNpy(path), InputError);
}

}  // namespace
}  // namespace endoscale
