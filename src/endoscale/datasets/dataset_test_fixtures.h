#pragma once

// Small SCARED and Hamlyn folders for the tests of this folder (dataset_readers_test,
// training_sequences_test): a tilted plane of known depth, random images. Test-only.

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>

#include "endoscale/core/scratch_dir_for_tests.h"

namespace endoscale::dataset_fixtures {

namespace fs = std::filesystem;

inline constexpr int kW = 64, kH = 48;
inline constexpr double kFx = 60, kFy = 58, kCx = 31.5, kCy = 23.5;

// A fresh folder of this test's own: CTest runs the tests of this file as parallel processes.
inline fs::path Fresh(const std::string& name) {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string test = std::string(info->test_suite_name()) + "_" + info->name();
  return ::endoscale::testing::ScratchDir("endoscale_dataset_readers_" + test + "_" + name);
}

inline cv::Mat TestImage(int seed) {
  cv::Mat image(kH, kW, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 255);
  return image;
}

// z of pixel (u, v): a tilted plane, 0 (unknown) in the left 8 columns.
inline float TrueDepth(int u, int v, int frame) {
  return u < 8 ? 0.f : static_cast<float>(40 + 0.5 * u + 0.25 * v + frame);
}

// SCARED's point map: (x, y, z) in mm per pixel. The reader must not depend on the order in
// which OpenCV hands the channels over, so the fixture stores them as (z, y, x).
inline cv::Mat PointMap(int frame) {
  cv::Mat points(kH, kW, CV_32FC3);
  for (int v = 0; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) {
      const float z = TrueDepth(u, v, frame);
      const float x = static_cast<float>((u - kCx) / kFx * z),
                  y = static_cast<float>((v - kCy) / kFy * z);
      points.at<cv::Vec3f>(v, u) = cv::Vec3f(z, y, x);
    }
  }
  return points;
}

// Uncompressed: OpenCV writes 3-channel float TIFFs as lossy SGI LogLuv by default.
inline void WritePoints(const fs::path& path, const cv::Mat& points) {
  ASSERT_TRUE(cv::imwrite(path.string(), points, {cv::IMWRITE_TIFF_COMPRESSION, 1})) << path;
}

inline void ExpectDepth(const fs::path& file, int frame) {
  const cv::Mat depth = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_32F) << file;
  ASSERT_EQ(depth.size(), cv::Size(kW, kH));
  for (int v = 0; v < kH; v += 7) {
    for (int u = 0; u < kW; u += 5) EXPECT_FLOAT_EQ(depth.at<float>(v, u), TrueDepth(u, v, frame));
  }
}

inline void WriteScaredCalibration(const fs::path& path) {
  cv::FileStorage fs(path.string(), cv::FileStorage::WRITE);
  fs << "R" << cv::Mat::eye(3, 3, CV_64F);
  fs << "T" << (cv::Mat_<double>(3, 1) << -4.3, 0, 0);
  fs << "M1" << (cv::Mat_<double>(3, 3) << kFx, 0, kCx, 0, kFy, kCy, 0, 0, 1);
  fs << "D1" << (cv::Mat_<double>(1, 5) << -0.1, 0.01, 0, 0, 0);
  fs << "M2" << (cv::Mat_<double>(3, 3) << kFx, 0, kCx + 1, 0, kFy, kCy, 0, 0, 1);
  fs << "D2" << (cv::Mat_<double>(1, 5) << -0.1, 0.01, 0, 0, 0);
}

inline fs::path MakeScared(bool with_video) {
  const fs::path root = Fresh(with_video ? "scared_video" : "scared");
  const fs::path k = root / "dataset_1" / "keyframe_1";
  fs::create_directories(k / "data" / "scene_points");
  WriteScaredCalibration(k / "endoscope_calibration.yaml");
  cv::imwrite((k / "Left_Image.png").string(), TestImage(1));
  cv::imwrite((k / "Right_Image.png").string(), TestImage(2));
  WritePoints(k / "left_depth_map.tiff", PointMap(0));
  if (with_video) {
    cv::VideoWriter video((k / "data" / "rgb.mp4").string(),
                          cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 25, cv::Size(kW, 2 * kH));
    if (!video.isOpened()) return {};
    for (int i = 0; i < 3; ++i) {
      cv::Mat stacked;
      cv::vconcat(TestImage(10 + i), TestImage(20 + i), stacked);
      video.write(stacked);
      cv::Mat points;
      cv::vconcat(PointMap(i), PointMap(100 + i), points);  // the right half differs
      char name[64];
      std::snprintf(name, sizeof(name), "scene_points%06d.tiff", i);
      WritePoints(k / "data" / "scene_points" / name, points);
    }
  }
  return root;
}

inline fs::path MakeHamlyn(const std::string& image_dir, const std::string& depth_dir,
                           bool three_by_four) {
  const fs::path root = Fresh("hamlyn_" + image_dir);
  const fs::path r = root / "rectified01";
  fs::create_directories(r / image_dir);
  fs::create_directories(r / depth_dir);
  std::ofstream k(r / "intrinsics.txt");
  k << kFx << " 0 " << kCx << (three_by_four ? " 0" : "") << "\n0 " << kFy << " " << kCy
    << (three_by_four ? " 0" : "") << "\n0 0 1" << (three_by_four ? " 0" : "") << "\n";
  for (int i = 1; i <= 3; ++i) {
    char stem[32];
    std::snprintf(stem, sizeof(stem), "%010d", i);
    cv::imwrite((r / image_dir / (std::string(stem) + ".jpg")).string(), TestImage(i));
    if (i == 3) continue;  // a frame without ground truth
    cv::Mat depth(kH, kW, CV_16U);
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u)
        depth.at<uint16_t>(v, u) = static_cast<uint16_t>(TrueDepth(u, v, 0));
    cv::imwrite((r / depth_dir / (std::string(stem) + ".png")).string(), depth);
  }
  return root;
}

}  // namespace endoscale::dataset_fixtures
