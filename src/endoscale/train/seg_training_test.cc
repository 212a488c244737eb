#include "endoscale/train/seg_training.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "endoscale/core/errors.h"
#include "endoscale/segmentation/segmenter.h"
#include "endoscale/synth/synth_dataset.h"

namespace endoscale::train {
namespace {

namespace fs = std::filesystem;

// A tiny rendered dataset, made once per test process: CTest runs the tests of this file as
// separate processes, perhaps at the same time, so each gets its own folder.
const std::string& TinyDataset() {
  // Fewer than 3 sequences: no val split, validation on the training frames.
  static const std::string dir = WriteSmallSynthDataset(
      (fs::temp_directory_path() /
       ("endoscale_seg_training_test_data_" +
        std::string(::testing::UnitTest::GetInstance()->current_test_info()->name())))
          .string(),
      /*sequences=*/2, /*frames=*/3, 96, 80, /*instruments=*/2, /*distortion=*/true);
  return dir;
}

SegTrainingOptions TinyOptions(const std::string& out) {
  SegTrainingOptions o;
  o.data_dir = TinyDataset();
  o.out_dir = (fs::temp_directory_path() / out).string();
  o.size = cv::Size(96, 80);
  o.batch = 2;
  o.learning_rate = 3e-3;
  o.threads = 1;  // one thread: bit-exact runs to compare
  return o;
}

TEST(TrainSegmenter, AFewEpochsReduceTheLoss) {
  SegTrainingOptions o = TinyOptions("endoscale_seg_training_reduce");
  fs::remove_all(o.out_dir);
  o.epochs = 4;
  std::ostringstream log;
  const SegTrainingResult r = TrainSegmenter(o, log, false);
  ASSERT_EQ(r.epochs.size(), 4u);
  EXPECT_EQ(r.train_frames, 6);
  EXPECT_LT(r.epochs.back().train_loss, 0.8 * r.epochs.front().train_loss);
  EXPECT_TRUE(fs::exists(r.weights));
  EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "log.csv"));

  // The weights serve as the "lite" segmenter.
  SegmenterOptions s;
  s.name = "lite";
  s.weights = r.weights;
  const auto segmenter = MakeSegmenter(s);
  const cv::Mat image = cv::imread(TinyDataset() + "/seq_000/000000.png");
  const Segmentation seg = segmenter->Segment(image);
  EXPECT_EQ(seg.labels.size(), image.size());
  EXPECT_EQ(seg.scores.channels(), 4);
  double max_label = 0;
  cv::minMaxLoc(seg.labels, nullptr, &max_label);
  EXPECT_LE(max_label, 3);
}

TEST(TrainSegmenter, ResumingAtAnEpochGivesTheUninterruptedLossCurve) {
  SegTrainingOptions whole = TinyOptions("endoscale_seg_training_whole");
  fs::remove_all(whole.out_dir);
  whole.epochs = 2;
  std::ostringstream log;
  const SegTrainingResult uninterrupted = TrainSegmenter(whole, log, false);

  SegTrainingOptions split = TinyOptions("endoscale_seg_training_split");
  fs::remove_all(split.out_dir);
  split.epochs = 1;
  const SegTrainingResult first = TrainSegmenter(split, log, false);
  split.epochs = 2;
  split.resume = true;
  const SegTrainingResult second = TrainSegmenter(split, log, false);
  ASSERT_EQ(second.epochs.size(), 1u);
  EXPECT_EQ(second.epochs[0].epoch, 2);
  EXPECT_DOUBLE_EQ(first.epochs[0].train_loss, uninterrupted.epochs[0].train_loss);
  EXPECT_DOUBLE_EQ(second.epochs[0].train_loss, uninterrupted.epochs[1].train_loss);
  EXPECT_DOUBLE_EQ(second.epochs[0].val_miou, uninterrupted.epochs[1].val_miou);
}

TEST(TrainSegmenter, BadOptionsAreNamed) {
  SegTrainingOptions o = TinyOptions("endoscale_seg_training_bad");
  o.size = cv::Size(100, 80);
  try {
    std::ostringstream log;
    TrainSegmenter(o, log, false);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("SegTrainingOptions.size: 100x80"), std::string::npos);
  }
  o = TinyOptions("endoscale_seg_training_bad");
  o.data_dir = "/nonexistent";
  std::ostringstream log;
  EXPECT_THROW(TrainSegmenter(o, log, false), InputError);
  o = TinyOptions("endoscale_seg_training_bad");
  fs::remove_all(o.out_dir);
  o.resume = true;
  EXPECT_THROW(TrainSegmenter(o, log, false), InputError);  // nothing to resume from
}

}  // namespace
}  // namespace endoscale::train
