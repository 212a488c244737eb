#include "endoscale/datasets/dataset_readers.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;

constexpr int kW = 64, kH = 48;
constexpr double kFx = 60, kFy = 58, kCx = 31.5, kCy = 23.5;

// A fresh folder of this test's own: CTest runs the tests of this file as parallel processes.
fs::path Fresh(const std::string& name) {
  const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  const fs::path d = fs::temp_directory_path() / ("endoscale_dataset_readers_" + test + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

cv::Mat TestImage(int seed) {
  cv::Mat image(kH, kW, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 255);
  return image;
}

// z of pixel (u, v): a tilted plane, 0 (unknown) in the left 8 columns.
float TrueDepth(int u, int v, int frame) {
  return u < 8 ? 0.f : static_cast<float>(40 + 0.5 * u + 0.25 * v + frame);
}

// SCARED's point map: (x, y, z) in mm per pixel. The reader must not depend on the order in
// which OpenCV hands the channels over, so the fixture stores them as (z, y, x).
cv::Mat PointMap(int frame) {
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
void WritePoints(const fs::path& path, const cv::Mat& points) {
  ASSERT_TRUE(cv::imwrite(path.string(), points, {cv::IMWRITE_TIFF_COMPRESSION, 1})) << path;
}

void ExpectDepth(const fs::path& file, int frame) {
  const cv::Mat depth = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_32F) << file;
  ASSERT_EQ(depth.size(), cv::Size(kW, kH));
  for (int v = 0; v < kH; v += 7) {
    for (int u = 0; u < kW; u += 5) EXPECT_FLOAT_EQ(depth.at<float>(v, u), TrueDepth(u, v, frame));
  }
}

void WriteScaredCalibration(const fs::path& path) {
  cv::FileStorage fs(path.string(), cv::FileStorage::WRITE);
  fs << "R" << cv::Mat::eye(3, 3, CV_64F);
  fs << "T" << (cv::Mat_<double>(3, 1) << -4.3, 0, 0);
  fs << "M1" << (cv::Mat_<double>(3, 3) << kFx, 0, kCx, 0, kFy, kCy, 0, 0, 1);
  fs << "D1" << (cv::Mat_<double>(1, 5) << -0.1, 0.01, 0, 0, 0);
  fs << "M2" << (cv::Mat_<double>(3, 3) << kFx, 0, kCx + 1, 0, kFy, kCy, 0, 0, 1);
  fs << "D2" << (cv::Mat_<double>(1, 5) << -0.1, 0.01, 0, 0, 0);
}

fs::path MakeScared(bool with_video) {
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

TEST(DatasetReaders, DetectsEachLayout) {
  const fs::path scared = MakeScared(false);
  EXPECT_EQ(DetectDatasetLayout(scared.string()), DatasetLayout::kScared);
  const fs::path synth = Fresh("detect_synth");
  std::ofstream(synth / "splits.json") << "{}";
  EXPECT_EQ(DetectDatasetLayout(synth.string()), DatasetLayout::kSynth);
  const fs::path hamlyn = Fresh("detect_hamlyn");
  fs::create_directories(hamlyn / "rectified01");
  std::ofstream(hamlyn / "rectified01" / "intrinsics.txt") << "1 0 1\n0 1 1\n0 0 1\n";
  EXPECT_EQ(DetectDatasetLayout(hamlyn.string()), DatasetLayout::kHamlyn);
  EXPECT_THROW(DetectDatasetLayout(Fresh("detect_none").string()), InputError);
  EXPECT_EQ(ParseDatasetLayout("hamlyn", "--layout"), DatasetLayout::kHamlyn);
  EXPECT_THROW(ParseDatasetLayout("kitti", "--layout"), InputError);
}

TEST(DatasetReaders, ScaredKeyframeGivesTheLeftCameraAndZ) {
  const fs::path root = MakeScared(false);
  const fs::path out = Fresh("scared_out");
  const ConvertedDataset c = ConvertScared(root.string(), out.string());
  ASSERT_EQ(c.sequences, std::vector<std::string>{"dataset_1_keyframe_1"});
  EXPECT_EQ(c.frames, 1);
  const Camera camera = LoadCamera((out / c.sequences[0] / "camera.yaml").string());
  EXPECT_EQ(camera.width(), kW);
  EXPECT_EQ(camera.height(), kH);
  EXPECT_DOUBLE_EQ(camera.params().fx, kFx);
  EXPECT_DOUBLE_EQ(camera.params().cx, kCx);  // M1, not M2
  ASSERT_EQ(camera.params().coeffs.size(), 5u);
  EXPECT_DOUBLE_EQ(camera.params().coeffs[0], -0.1);
  ExpectDepth(out / c.sequences[0] / "000000.depth.tiff", 0);
  EXPECT_TRUE(fs::exists(out / c.sequences[0] / "000000.png"));
}

TEST(DatasetReaders, ScaredVideoTakesTheTopHalfOfItsPoints) {
  const fs::path root = MakeScared(true);
  if (root.empty()) GTEST_SKIP() << "this OpenCV cannot write mp4v";
  const fs::path out = Fresh("scared_video_out");
  ConvertOptions o;
  o.every = 2;  // frames 0 and 2
  const ConvertedDataset c = ConvertScared(root.string(), out.string(), o);
  ASSERT_EQ(c.sequences.size(), 2u);
  EXPECT_EQ(c.sequences[1], "dataset_1_keyframe_1_video");
  EXPECT_EQ(c.frames, 3);
  ExpectDepth(out / c.sequences[1] / "000000.depth.tiff", 0);
  ExpectDepth(out / c.sequences[1] / "000002.depth.tiff", 2);
  EXPECT_FALSE(fs::exists(out / c.sequences[1] / "000001.png"));
  const cv::Mat frame = cv::imread((out / c.sequences[1] / "000002.png").string());
  EXPECT_EQ(frame.size(), cv::Size(kW, kH));
}

TEST(DatasetReaders, ScaredWithoutItsImageNamesTheFile) {
  const fs::path root = MakeScared(false);
  fs::remove(root / "dataset_1" / "keyframe_1" / "Left_Image.png");
  try {
    ConvertScared(root.string(), Fresh("scared_bad_out").string());
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Left_Image.png"), std::string::npos) << e.what();
  }
}

fs::path MakeHamlyn(const std::string& image_dir, const std::string& depth_dir,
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

TEST(DatasetReaders, HamlynReadsBothReleases) {
  for (const auto& [images, depths, three_by_four] :
       {std::tuple<std::string, std::string, bool>{"image01", "depth01", false},
        std::tuple<std::string, std::string, bool>{"color", "depth", true}}) {
    const fs::path root = MakeHamlyn(images, depths, three_by_four);
    const fs::path out = Fresh("hamlyn_out_" + images);
    const ConvertedDataset c = ConvertHamlyn(root.string(), out.string());
    ASSERT_EQ(c.sequences, std::vector<std::string>{"rectified01"});
    EXPECT_EQ(c.frames, 2) << images;  // the third has no depth
    const Camera camera = LoadCamera((out / "rectified01" / "camera.yaml").string());
    EXPECT_DOUBLE_EQ(camera.params().fy, kFy);
    EXPECT_DOUBLE_EQ(camera.params().cy, kCy);
    EXPECT_FALSE(camera.HasDistortion());
    const cv::Mat depth =
        cv::imread((out / "rectified01" / "000000.depth.tiff").string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(depth.type(), CV_32F);
    EXPECT_FLOAT_EQ(depth.at<float>(10, 20),
                    static_cast<float>(static_cast<uint16_t>(TrueDepth(20, 10, 0))));
    EXPECT_FLOAT_EQ(depth.at<float>(10, 2), 0.f);
  }
}

TEST(DatasetReaders, HamlynRejectsAMalformedIntrinsicsFile) {
  const fs::path root = MakeHamlyn("image01", "depth01", false);
  std::ofstream(root / "rectified01" / "intrinsics.txt") << "1 2 3 4\n";
  try {
    ConvertHamlyn(root.string(), Fresh("hamlyn_bad_out").string());
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("intrinsics.txt: expected a 3x3 or 3x4 matrix, got 4"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace endoscale
