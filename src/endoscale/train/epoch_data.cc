#include "endoscale/train/epoch_data.h"

#include <ATen/ATen.h>
#include <torch/optim/adam.h>

#include <algorithm>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"

namespace endoscale::train {

at::Tensor RgbTensorFromBgr(const cv::Mat& bgr) {
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return at::from_blob(rgb.data, {rgb.rows, rgb.cols, 3}, at::kByte)
      .permute({2, 0, 1})
      .to(at::kFloat)
      .div(255)
      .contiguous();
}

std::mt19937_64 EpochGenerator(uint64_t seed, int epoch) {
  return std::mt19937_64(seed * 1000003 + static_cast<uint64_t>(epoch));
}

std::vector<int> ShuffledOrder(size_t count, std::mt19937_64& rng) {
  std::vector<int> order(count);
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  return order;
}

void SetAdamLearningRate(torch::optim::Optimizer& optimizer, double learning_rate) {
  for (auto& group : optimizer.param_groups())
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(learning_rate);
}

void CheckTrainingBasics(const std::string& options, const TrainingBasics& b) {
  const auto bad = [&](const std::string& field, const std::string& problem) {
    throw OptionError(options + "." + field, problem);
  };
  if (b.data_dir.empty()) bad("data_dir", "a dataset directory is required");
  if (b.out_dir.empty()) bad("out_dir", "an output directory is required");
  if (b.epochs < b.min_epochs) bad("epochs", "must be >= " + std::to_string(b.min_epochs));
  if (b.batch < 1) bad("batch", "must be >= 1");
  const int m = b.size_multiple;
  if (b.size.width < m || b.size.height < m || b.size.width % m || b.size.height % m) {
    bad("size", std::to_string(b.size.width) + "x" + std::to_string(b.size.height) +
                    ": both sides must be positive multiples of " + std::to_string(m));
  }
  if (!(b.learning_rate > 0)) bad("learning_rate", "must be positive");
  if (b.lr_step_epochs < 0) bad("lr_step_epochs", "must be >= 0");
  if (b.threads < 0) bad("threads", "must be >= 0");
}

}  // namespace endoscale::train
