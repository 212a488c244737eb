#include "endoscale/datasets/training_sequences.h"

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

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

CameraParams PinholeParams(int width, int height) {
  CameraParams p;
  p.width = width;
  p.height = height;
  p.fx = kFx;
  p.fy = kFy;
  p.cx = kCx;
  p.cy = kCy;
  return p;
}

// A synth-layout folder: sequences seq_000 (train, 5 frames) and seq_001 (val, 4 frames).
fs::path MakeSynth() {
  const fs::path root = Fresh("synth");
  std::ofstream(root / "splits.json") << R"({"train": ["seq_000"], "val": ["seq_001"]})";
  for (const auto& [name, frames] : {std::pair<std::string, int>{"seq_000", 5}, {"seq_001", 4}}) {
    fs::create_directories(root / name);
    SaveCamera(Camera(PinholeParams(kW, kH)), (root / name / "camera.yaml").string());
    for (int f = 0; f < frames; ++f) {
      char stem[16];
      std::snprintf(stem, sizeof(stem), "%06d", f);
      cv::imwrite((root / name / (std::string(stem) + ".png")).string(), TestImage(f));
      cv::imwrite((root / name / (std::string(stem) + ".mask.png")).string(),
                  cv::Mat::zeros(kH, kW, CV_8U));
      cv::imwrite((root / name / (std::string(stem) + ".depth.tiff")).string(),
                  cv::Mat(kH, kW, CV_32F, cv::Scalar(50.f + f)));
    }
  }
  return root;
}

TEST(TrainingSequences, SynthListsItsSplitsSequencesAndTheirDepth) {
  const fs::path root = MakeSynth();
  const auto sequences = ListTrainingSequences(root.string(), TrainingLayout::kSynth);
  ASSERT_EQ(sequences.size(), 2u);
  EXPECT_EQ(sequences[0].name, "seq_000");
  EXPECT_EQ(sequences[0].frames, 5);  // the masks beside the frames are not frames
  EXPECT_EQ(sequences[1].frames, 4);
  EXPECT_DOUBLE_EQ(sequences[0].camera.fy, kFy);
  const cv::Mat depth = ReadTrainingDepth(sequences[1], 3);
  ASSERT_EQ(depth.type(), CV_32F);
  EXPECT_FLOAT_EQ(depth.at<float>(5, 5), 53.f);

  const TrainingSplit split =
      SplitTrainingFrames(root.string(), TrainingLayout::kSynth, sequences, {});
  const std::vector<FrameRef> train = {{0, 1}, {0, 2}, {0, 3}};
  EXPECT_EQ(split.train, train);    // every frame with both neighbours
  EXPECT_EQ(split.val.size(), 4u);  // every validation frame, for the depth metrics
  const std::vector<FrameRef> val_targets = {{1, 1}, {1, 2}};
  EXPECT_EQ(split.val_targets, val_targets);
}

// The camera poses of synth's NNNNNN.json: read where a frame has one, nullopt where not, and
// a file that is not a rigid transform is refused by name.
TEST(TrainingSequences, SynthFramesGiveTheirTrueCameraPose) {
  const fs::path root = MakeSynth();
  const fs::path seq = root / "seq_000";
  std::ofstream(seq / "000001.json")
      << R"({"instruments": [], "world_from_cam": [0, -1, 0, 1.5, 1, 0, 0, -2, 0, 0, 1, 3,
                                                   0, 0, 0, 1]})";
  std::ofstream(seq / "000002.json") << R"({"instruments": []})";
  std::ofstream(seq / "000003.json") << R"({"world_from_cam": [2, 0, 0, 0, 0, 1, 0, 0,
                                                             0, 0, 1, 0, 0, 0, 0, 1]})";
  const auto sequences = ListTrainingSequences(root.string(), TrainingLayout::kSynth);
  ASSERT_EQ(sequences[0].poses.size(), 5u);
  EXPECT_FALSE(ReadTrainingPose(sequences[0], 0).has_value());  // no file
  const auto pose = ReadTrainingPose(sequences[0], 1);
  ASSERT_TRUE(pose.has_value());
  EXPECT_DOUBLE_EQ((*pose)(0, 1), -1);
  EXPECT_DOUBLE_EQ((*pose)(1, 3), -2);
  EXPECT_DOUBLE_EQ((*pose)(2, 3), 3);
  EXPECT_FALSE(ReadTrainingPose(sequences[0], 2).has_value());  // a file without the pose
  const std::string error = ErrorOf([&] { ReadTrainingPose(sequences[0], 3); });
  EXPECT_NE(error.find("000003.json"), std::string::npos) << error;
  EXPECT_NE(error.find("not a rigid transform"), std::string::npos) << error;
  EXPECT_FALSE(ReadTrainingPose(sequences[0], 9).has_value());  // no such frame
}

TEST(TrainingSequences, SynthFramesGiveTheirLabels) {
  const fs::path root = MakeSynth();
  const fs::path seq = root / "seq_000";
  cv::Mat labels(kH, kW, CV_8U, cv::Scalar(0));
  labels.rowRange(2, 5).setTo(1);
  cv::imwrite((seq / "000001.mask.png").string(), labels);
  cv::imwrite((seq / "000002.mask.png").string(), cv::Mat::zeros(kH + 2, kW, CV_8U));
  fs::remove(seq / "000003.mask.png");
  const auto sequences = ListTrainingSequences(root.string(), TrainingLayout::kSynth);
  const cv::Mat read = ReadTrainingLabels(sequences[0], 1);
  ASSERT_EQ(read.type(), CV_8U);
  EXPECT_EQ(cv::countNonZero(read != labels), 0);
  const std::string error = ErrorOf([&] { ReadTrainingLabels(sequences[0], 2); });
  EXPECT_NE(error.find("000002.mask.png"), std::string::npos) << error;
  EXPECT_TRUE(ReadTrainingLabels(sequences[0], 3).empty());  // no file
  EXPECT_TRUE(ReadTrainingLabels(sequences[0], 9).empty());  // no such frame
}

TEST(TrainingSequences, ScaredVideoIsTheLeftHalfWithItsCalibrationAndPoints) {
  const fs::path root = MakeScared(/*with_video=*/true);
  if (root.empty()) GTEST_SKIP() << "this OpenCV cannot write mp4v";
  const auto sequences = ListTrainingSequences(root.string(), TrainingLayout::kScared);
  ASSERT_EQ(sequences.size(), 2u);
  const TrainingSequence& s = sequences[0];
  EXPECT_EQ(s.name, "dataset_1/keyframe_1");
  // The keyframe with its full ground truth: a sequence of one frame, held out.
  const TrainingSequence& keyframe = sequences[1];
  EXPECT_EQ(keyframe.name, "dataset_1/keyframe_1/keyframe");
  EXPECT_EQ(keyframe.frames, 1);
  const cv::Mat keyframe_depth = ReadTrainingDepth(keyframe, 0);
  ASSERT_EQ(keyframe_depth.size(), cv::Size(kW, kH));
  EXPECT_FLOAT_EQ(keyframe_depth.at<float>(10, 20), TrueDepth(20, 10, 0));
  const TrainingSplit by_fraction =
      SplitTrainingFrames(root.string(), TrainingLayout::kScared, sequences, {});
  ASSERT_EQ(by_fraction.val.size(), 2u);  // the video's last frame and the keyframe
  EXPECT_EQ(by_fraction.val[1].sequence, 1);
  EXPECT_EQ(s.frames, 3);
  EXPECT_TRUE(s.stacked_stereo);
  EXPECT_EQ(s.camera.width, kW);
  EXPECT_EQ(s.camera.height, kH);      // the left image's, not the stacked frame's
  EXPECT_DOUBLE_EQ(s.camera.cx, kCx);  // M1
  const cv::Mat depth = ReadTrainingDepth(s, 2);
  ASSERT_EQ(depth.size(), cv::Size(kW, kH));
  EXPECT_FLOAT_EQ(depth.at<float>(10, 20), TrueDepth(20, 10, 2));  // the top (left) half

  // AF-SfMLearner's split files: tab-separated, its own folder names, 1-based frame files.
  const fs::path split_file = root / "train_files.txt";
  std::ofstream(split_file) << "dataset1/keyframe1\t2\tl\n\n";
  TrainingSplitOptions o;
  o.train_file = split_file.string();
  const TrainingSplit split =
      SplitTrainingFrames(root.string(), TrainingLayout::kScared, sequences, o);
  ASSERT_EQ(split.train.size(), 1u);
  EXPECT_EQ(split.train[0].frame, 1);  // file 2 is video frame 1
  EXPECT_TRUE(split.val.empty());

  std::ofstream(split_file) << "dataset1/keyframe1 2 l\ndataset1/keyframe1 2 r\n";
  EXPECT_NE(ErrorOf([&] {
              SplitTrainingFrames(root.string(), TrainingLayout::kScared, sequences, o);
            }).find("train_files.txt:2: side 'r'"),
            std::string::npos);
  std::ofstream(split_file) << "dataset1/keyframe1 1 l\n";  // video frame 0: no frame before it
  EXPECT_NE(ErrorOf([&] {
              SplitTrainingFrames(root.string(), TrainingLayout::kScared, sequences, o);
            }).find("lacks a neighbour"),
            std::string::npos);
  std::ofstream(split_file) << "dataset9/keyframe1 2 l\n";
  EXPECT_NE(ErrorOf([&] {
              SplitTrainingFrames(root.string(), TrainingLayout::kScared, sequences, o);
            }).find("train_files.txt:1: no sequence 'dataset9/keyframe1'"),
            std::string::npos);
  // The message gives the data's sequences, and the one a name was likely meant to be.
  EXPECT_NE(ErrorOf([&] {
              SplitTrainingFrames(root.string(), TrainingLayout::kScared, sequences, o);
            }).find("sequences: " + sequences[0].name),
            std::string::npos);
  std::ofstream(split_file) << sequences[0].name.substr(0, sequences[0].name.size() - 1)
                            << " 2 l\n";
  EXPECT_NE(ErrorOf([&] {
              SplitTrainingFrames(root.string(), TrainingLayout::kScared, sequences, o);
            }).find("did you mean '" + sequences[0].name + "'?"),
            std::string::npos);
  std::ofstream(split_file) << "dataset1/keyframe1 two l\n";
  EXPECT_NE(ErrorOf([&] {
              SplitTrainingFrames(root.string(), TrainingLayout::kScared, sequences, o);
            }).find("frame 'two' is not an integer"),
            std::string::npos);
}

TEST(TrainingSequences, HamlynFramesWithAndWithoutGroundTruth) {
  const fs::path root = MakeHamlyn("image01", "depth01", false);
  const auto sequences = ListTrainingSequences(root.string(), TrainingLayout::kHamlyn);
  ASSERT_EQ(sequences.size(), 1u);
  EXPECT_EQ(sequences[0].name, "rectified01");
  EXPECT_EQ(sequences[0].frames, 3);  // all images train; only two have depth
  EXPECT_DOUBLE_EQ(sequences[0].camera.fy, kFy);
  EXPECT_FALSE(ReadTrainingDepth(sequences[0], 0).empty());
  EXPECT_TRUE(ReadTrainingDepth(sequences[0], 2).empty());
}

TEST(TrainingSequences, VideoLayoutReadsVideosAndFrameFoldersWithOneCalibration) {
  const fs::path root = Fresh("videos");
  const fs::path calibration = Fresh("videos_calibration") / "camera.yaml";
  SaveCamera(Camera(PinholeParams(kW, kH)), calibration.string());
  {
    cv::VideoWriter video((root / "clip.mp4").string(), cv::VideoWriter::fourcc('m', 'p', '4', 'v'),
                          25, cv::Size(kW, kH));
    if (!video.isOpened()) GTEST_SKIP() << "this OpenCV cannot write mp4v";
    for (int i = 0; i < 5; ++i) video.write(TestImage(i));
  }
  fs::create_directories(root / "frames");
  for (int i = 0; i < 4; ++i)
    cv::imwrite((root / "frames" / ("f" + std::to_string(i) + ".png")).string(), TestImage(i));
  cv::imwrite((root / "frames" / "f0.mask.png").string(), cv::Mat::zeros(kH, kW, CV_8U));
  std::ofstream(root / "notes.txt") << "not a frame";

  const auto sequences =
      ListTrainingSequences(root.string(), TrainingLayout::kVideo, calibration.string());
  ASSERT_EQ(sequences.size(), 2u);
  EXPECT_EQ(sequences[0].name, "clip.mp4");
  EXPECT_EQ(sequences[0].frames, 5);
  EXPECT_EQ(sequences[1].name, "frames");
  EXPECT_EQ(sequences[1].frames, 4);
  EXPECT_EQ(sequences[1].depth_format, DepthFileFormat::kNone);
  // A folder linked in (as a merged dataset's are) is a sequence under the link's name, not
  // under where the link leads ("frames").
  fs::create_directory_symlink(root / "frames", root / "linked");
  const auto with_link =
      ListTrainingSequences(root.string(), TrainingLayout::kVideo, calibration.string());
  ASSERT_EQ(with_link.size(), 3u);
  EXPECT_EQ(with_link[2].name, "linked");
  EXPECT_EQ(with_link[2].frames, 4);

  EXPECT_THROW(ListTrainingSequences(root.string(), TrainingLayout::kVideo), InputError);
  SaveCamera(Camera(PinholeParams(2 * kW, 2 * kH)), calibration.string());
  EXPECT_NE(ErrorOf([&] {
              ListTrainingSequences(root.string(), TrainingLayout::kVideo, calibration.string());
            }).find("is calibrated for 128x96, the frames of"),
            std::string::npos);
}

TEST(TrainingSequences, WithoutSplitFilesTheLastFramesOfEachSequenceAreHeldOut) {
  TrainingSequence s;
  s.frames = 20;
  TrainingSplitOptions o;  // val_fraction 0.1: 2 frames, raised to 3
  const TrainingSplit split = SplitTrainingFrames("", TrainingLayout::kVideo, {s}, o);
  ASSERT_EQ(split.val.size(), 3u);
  EXPECT_EQ(split.val.front().frame, 17);
  ASSERT_EQ(split.val_targets.size(), 1u);  // 18: its neighbours are held out too
  EXPECT_EQ(split.val_targets[0].frame, 18);
  ASSERT_EQ(split.train.size(), 15u);  // targets 1..15: frame 16 is the last training frame
  EXPECT_EQ(split.train.back().frame, 15);
  o.val_fraction = 0;
  EXPECT_TRUE(SplitTrainingFrames("", TrainingLayout::kVideo, {s}, o).val.empty());
  o.val_fraction = 1;
  EXPECT_THROW(SplitTrainingFrames("", TrainingLayout::kVideo, {s}, o), InputError);
}

TEST(TrainingSequences, AFolderOfAnotherLayoutSaysWhatWasExpected) {
  const fs::path root = Fresh("empty");
  EXPECT_NE(ErrorOf([&] {
              ListTrainingSequences(root.string(), TrainingLayout::kScared);
            }).find("no sequence in the scared layout"),
            std::string::npos);
  EXPECT_EQ(ParseTrainingLayout("video", "--layout"), TrainingLayout::kVideo);
  EXPECT_THROW(ParseTrainingLayout("kitti", "--layout"), InputError);
}

}  // namespace
}  // namespace endoscale
