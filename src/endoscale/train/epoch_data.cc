#include "endoscale/train/epoch_data.h"

#include <ATen/ATen.h>
#include <torch/optim/adam.h>

#include <algorithm>
#include <numeric>
#include <opencv2/imgproc.hpp>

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

}  // namespace endoscale::train
