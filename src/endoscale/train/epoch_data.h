#pragma once

// What the two trainers (seg_training, depth_training) share to build an epoch's batches.
// Internal to the train target: not installed.

#include <ATen/core/Tensor.h>
#include <torch/optim/optimizer.h>

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <random>
#include <string>
#include <vector>

namespace endoscale::train {

// (3, H, W) float RGB in [0, 1] of a BGR CV_8UC3 image; the tensor owns its data.
at::Tensor RgbTensorFromBgr(const cv::Mat& bgr);

// The generator of an epoch, seeded from (seed, epoch) alone. The epoch's order is drawn from
// it first (ShuffledOrder) and the batches' augmentation after, so that a run resumed at an
// epoch boundary continues exactly as an uninterrupted one.
std::mt19937_64 EpochGenerator(uint64_t seed, int epoch);

// 0 .. count - 1 shuffled with `rng`.
std::vector<int> ShuffledOrder(size_t count, std::mt19937_64& rng);

// What both trainings' options must hold (their Check()s): a dataset and an output folder,
// epochs and batch >= 1, a network size whose sides are positive multiples of `size_multiple`,
// a positive learning rate, lr_step_epochs and threads >= 0. Throws OptionError naming
// "<options>.<field>" (options: "DepthTrainingOptions", "SegTrainingOptions").
struct TrainingBasics {
  const std::string& data_dir;
  const std::string& out_dir;
  int epochs, batch;
  cv::Size size;
  int size_multiple;
  double learning_rate;
  int lr_step_epochs, threads;
  int min_epochs = 1;  // 0 where a run may only validate its starting weights
};
void CheckTrainingBasics(const std::string& options, const TrainingBasics& basics);

// Sets the learning rate of every parameter group of an Adam optimiser.
void SetAdamLearningRate(torch::optim::Optimizer& optimizer, double learning_rate);

}  // namespace endoscale::train
