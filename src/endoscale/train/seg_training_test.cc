#include "endoscale/train/seg_training.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "endoscale/core/errors.h"
#include "endoscale/core/scratch_dir_for_tests.h"
#include "endoscale/segmentation/lite_unet.h"
#include "endoscale/segmentation/segmenter.h"
#include "endoscale/synth/synth_dataset.h"

namespace endoscale::train {
namespace {

namespace fs = std::filesystem;

using testing::ScratchDir;

// A tiny rendered dataset, made once per test process: CTest runs the tests of this file as
// separate processes, perhaps at the same time, so each gets its own folder.
const std::string& TinyDataset() {
  // Fewer than 3 sequences: no val split, validation on the training frames.
  static const std::string dir = WriteSmallSynthDataset(
      ScratchDir("endoscale_seg_training_test_data_" +
                 std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()))
          .string(),
      /*sequences=*/2, /*frames=*/3, 96, 80, /*instruments=*/2, /*distortion=*/true);
  return dir;
}

SegTrainingOptions TinyOptions(const std::string& out) {
  SegTrainingOptions o;
  o.data_dir = TinyDataset();
  o.out_dir = ScratchDir(out).string();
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

TEST(TrainSegmenter, HeavyAugmentationResumesExactly) {
  SegTrainingOptions whole = TinyOptions("endoscale_seg_training_heavy_whole");
  fs::remove_all(whole.out_dir);
  whole.augmentation = SegAugmentation::kHeavy;
  whole.epochs = 2;
  std::ostringstream log;
  const SegTrainingResult uninterrupted = TrainSegmenter(whole, log, false);
  SegTrainingOptions basic = TinyOptions("endoscale_seg_training_heavy_basic");
  fs::remove_all(basic.out_dir);
  basic.epochs = 1;
  const SegTrainingResult plain = TrainSegmenter(basic, log, false);
  // The heavy augmentation changes what is trained on.
  EXPECT_NE(plain.epochs[0].train_loss, uninterrupted.epochs[0].train_loss);

  SegTrainingOptions split = whole;
  split.out_dir = ScratchDir("endoscale_seg_training_heavy_split").string();
  fs::remove_all(split.out_dir);
  split.epochs = 1;
  TrainSegmenter(split, log, false);
  split.epochs = 2;
  split.resume = true;
  const SegTrainingResult second = TrainSegmenter(split, log, false);
  ASSERT_EQ(second.epochs.size(), 1u);
  EXPECT_DOUBLE_EQ(second.epochs[0].train_loss, uninterrupted.epochs[1].train_loss);
  EXPECT_DOUBLE_EQ(second.epochs[0].val_miou, uninterrupted.epochs[1].val_miou);
}

TEST(TrainSegmenter, InitStartsFromTheGivenWeights) {
  SegTrainingOptions first = TinyOptions("endoscale_seg_training_init_first");
  fs::remove_all(first.out_dir);
  first.epochs = 2;
  std::ostringstream log;
  const SegTrainingResult trained = TrainSegmenter(first, log, false);

  // With a learning rate too small to move them, the weights after an epoch are the ones the
  // run started from: the trained ones with --init (to float16's rounding), random ones without.
  auto max_difference = [](const std::string& a_path, const std::string& b_path) {
    LiteUnet a = LoadLiteUnet(a_path), b = LoadLiteUnet(b_path);
    double worst = 0;
    for (const auto& p : a->named_parameters()) {
      const at::Tensor q = b->named_parameters()[p.key()];
      worst = std::max(worst, (p.value() - q).abs().max().item<double>());
    }
    return worst;
  };
  SegTrainingOptions from = TinyOptions("endoscale_seg_training_init_from");
  from.learning_rate = 1e-12;
  from.epochs = 1;
  from.init_weights = trained.weights;
  fs::remove_all(from.out_dir);
  const SegTrainingResult initialised = TrainSegmenter(from, log, false);
  EXPECT_LT(max_difference(initialised.weights, trained.weights), 1e-6);
  from.init_weights.clear();
  from.seed = 7;
  fs::remove_all(from.out_dir);
  const SegTrainingResult random = TrainSegmenter(from, log, false);
  EXPECT_GT(max_difference(random.weights, trained.weights), 1e-2);

  from.init_weights = "/nonexistent/lite.pt";
  fs::remove_all(from.out_dir);
  EXPECT_THROW(TrainSegmenter(from, log, false), InputError);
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
