#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <ostream>
#include <string>
#include <vector>

namespace endoscale::train {

// How much the training images are varied (SegTrainingOptions::augmentation).
enum class SegAugmentation {
  kBasic,  // flips; brightness, contrast, per-channel gain, gamma
  // Basic, and what real recordings add: a random zoomed crop (scale 0.6-1; half the samples),
  // blur (sigma 0.3-1.5 px; 30 %), sensor noise (sigma up to 8 grey levels; half), JPEG
  // compression at quality 15-85 (block artefacts like a video codec's; half), saturation
  // 0.5-1.5 (all).
  kHeavy,
};
// "basic" or "heavy" (throws InputError naming `what` for another name).
SegAugmentation ParseSegAugmentation(const std::string& name, const std::string& what);

// Training of the lite U-Net (segmentation/lite_unet.h) for the parts labels on a dataset in
// `endoscale synth`'s layout (splits.json, <sequence>/NNNNNN.png and NNNNNN.mask.png).
struct SegTrainingOptions {
  std::string data_dir, out_dir;
  int epochs = 10;
  int batch = 4;
  cv::Size size{320, 256};  // training (and inference) size, sides multiples of 16
  double learning_rate = 1e-3;
  int lr_step_epochs = 0;  // halve the learning rate every this many epochs (0: never)
  int threads = 0;         // 0: all cores
  // Where the network trains and validates: "cpu", "cuda", "cuda:N" (CheckDevice); images are
  // augmented on the CPU. The weights file holds CPU tensors; checkpoint.pt is read onto the
  // run's device whichever wrote it.
  std::string device = "cpu";
  uint64_t seed = 1;
  int max_frames = 0;   // 0: every training frame; else the first N (quick runs)
  bool resume = false;  // continue from out_dir/checkpoint.pt
  SegAugmentation augmentation = SegAugmentation::kBasic;
  // Weights to start from (a file SaveLiteUnet wrote, e.g. models/lite_unet_parts.pt): fine-
  // tuning. Empty: random weights drawn from `seed`. Ignored by a resume.
  std::string init_weights;
  void Check() const;  // throws InputError naming the option
};

struct SegEpochLog {
  int epoch = 0;
  double train_loss = 0, val_loss = 0;
  std::array<double, 4> val_iou{};  // background, shaft, wrist, jaws
  double val_miou = 0;              // mean over the four classes
  double seconds = 0, samples_per_second = 0;
};

struct SegTrainingResult {
  std::vector<SegEpochLog> epochs;  // this run's (after a resume: the new ones)
  std::string weights;              // out_dir/lite_unet_parts.pt: the best epoch's, float16
  int train_frames = 0, val_frames = 0;
};

// Adam on class-weighted cross-entropy (weights 1 / sqrt(class frequency) of the training
// labels), with the augmentation of `augmentation` drawn from (seed, epoch), so that a run resumed
// at an epoch boundary continues exactly as an uninterrupted one. Validates on the "val" split (the
// training frames when it is empty) after each epoch: loss and per-class IoU. Writes
// out_dir/log.csv (one row per epoch), out_dir/checkpoint.pt (model, optimiser, epoch) after every
// epoch and the best epoch's weights. Progress to `log`. Throws InputError for bad options, a
// dataset without frames or unreadable files.
SegTrainingResult TrainSegmenter(const SegTrainingOptions& options, std::ostream& log,
                                 bool progress_bar);

// Adapts the lite U-Net in `init_weights` to another look without labels: its batch norm
// statistics are re-estimated on the frames `next_frame(image)` gives until it returns false
// (8-bit BGR, any size; AdaBN, see segmentation/lite_unet.h's AdaptBatchNormStatistics, which
// holds one batch of `batch` frames at a time), its learnt weights kept, and the result is saved
// to `out_weights` (float16, as train seg saves). For a user's endoscope: a few hundred of its
// frames. Returns the number of frames. Throws InputError naming the file for unreadable weights
// or an unwritable output, and for no frame or a frame that is not 8-bit BGR; `batch` must be
// >= 1 (a check).
int AdaptSegmenterStatistics(const std::string& init_weights,
                             const std::function<bool(cv::Mat&)>& next_frame,
                             const std::string& out_weights, int batch = 8, int threads = 0);

}  // namespace endoscale::train
