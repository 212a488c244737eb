#include "endoscale/datasets/dataset_readers.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/datasets/dataset_test_fixtures.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;
using namespace dataset_fixtures;  // NOLINT: the fixtures of this folder's tests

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
