#include "endoscale/io/npy.h"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/core.hpp>
#include <string>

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

// Hostile headers: a shape claiming 10^10 elements, or one whose product overflows 64 bits,
// is refused before any allocation; an empty array (fuzz/regressions/relative_map: memcpy from
// an empty vector) reads as empty, and a map of no pixels is refused by NpyToMat.
TEST(Npy, HostileShapesAreRefusedBeforeAllocating) {
  const auto write = [](const std::string& name, const std::string& shape) {
    std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + shape + "), }";
    header.resize(118, ' ');
    header += '\n';
    const std::string path = ::testing::TempDir() + "/" + name;
    std::ofstream(path, std::ios::binary)
        << std::string("\x93NUMPY\x01\x00", 8) << static_cast<char>(header.size() & 0xFF)
        << static_cast<char>(header.size() >> 8) << header << std::string(16, '\0');
    return path;
  };
  for (const std::string shape :
       {"100000, 100000", "4294967296, 4294967296, 16", "99999999999999999999999"}) {
    SCOPED_TRACE(shape);
    try {
      ReadNpy(write("hostile.npy", shape));
      ADD_FAILURE() << "read";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("needs more bytes than the file holds"),
                std::string::npos)
          << e.what();
    }
  }
  const NpyArray empty = ReadNpy(write("empty.npy", "0, 5"));
  EXPECT_TRUE(empty.data.empty());
  EXPECT_THROW(NpyToMat(empty, "empty.npy"), InputError);
  const NpyArray four = ReadNpy(write("four.npy", "2, 2"));
  EXPECT_EQ(NpyToMat(four, "four.npy").size(), cv::Size(2, 2));
}

}  // namespace
}  // namespace endoscale
