#include "endoscale/io/ply.h"

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

Camera TestCamera() {
  CameraParams p;
  p.width = 8;
  p.height = 6;
  p.fx = p.fy = 10;
  p.cx = 3.5;
  p.cy = 2.5;
  return Camera(p);
}

TEST(PointCloudPly, WritesKnownPixelsAsPointsOnTheirRays) {
  const Camera camera = TestCamera();
  cv::Mat depth(6, 8, CV_32F, cv::Scalar(0));
  depth.at<float>(2, 3) = 50;  // one known pixel
  depth.at<float>(4, 6) = 20;
  const std::string path = ::testing::TempDir() + "/cloud.ply";
  EXPECT_EQ(WritePointCloudPly(path, depth, cv::Mat(), camera, 1), 2u);
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  const size_t end = bytes.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  EXPECT_NE(bytes.find("element vertex 2"), std::string::npos);
  ASSERT_EQ(bytes.size(), end + 11 + 2 * 15);
  float xyz[3];
  std::memcpy(xyz, bytes.data() + end + 11, 12);
  EXPECT_NEAR(xyz[0], (3 - 3.5) / 10 * 50, 1e-4);
  EXPECT_NEAR(xyz[1], (2 - 2.5) / 10 * 50, 1e-4);
  EXPECT_FLOAT_EQ(xyz[2], 50);
}

TEST(PointCloudPly, RejectsMismatchedInputs) {
  const Camera camera = TestCamera();
  EXPECT_THROW(WritePointCloudPly(::testing::TempDir() + "/x.ply", cv::Mat(5, 5, CV_32F), cv::Mat(),
                                  camera, 1),
               InputError);
  EXPECT_THROW(RayGrid(camera, 0), InputError);
}

}  // namespace
}  // namespace endoscale
