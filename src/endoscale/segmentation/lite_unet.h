#pragma once

// A small U-Net for instrument part segmentation, the project's own default segmenter
// (UNet11 is 20x larger and takes 1.7 s a frame on this 2-core machine; this one is meant to
// run in tens of milliseconds and to be trained here, on synthetic data). LibTorch header:
// include only where the network is built or trained.
//
//   encoder: 4 levels of two 3x3 conv + batch norm + ReLU blocks (16, 32, 64, 128 channels),
//            2x2 max pooling between them, a 128-channel bottleneck at 1/16;
//   decoder: bilinear 2x upsampling, concatenation with the encoder level, a two-conv block
//            (64, 32, 16, 16 channels); a 1x1 head with `classes` outputs (logits).
// Input: RGB in [0, 1] normalised with ImageNet's mean and std, sides multiples of 16.

#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>

#include <functional>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <string>
#include <vector>

namespace endoscale {

struct LiteUnetImpl : torch::nn::Module {
  explicit LiteUnetImpl(int classes = 4);
  // x: (B, 3, H, W) normalised RGB; returns logits (B, classes, H, W).
  at::Tensor forward(const at::Tensor& x);
  int classes() const { return classes_; }
  // The input size it was trained at (width, height), which inference resizes to.
  cv::Size input_size() const;
  void set_input_size(cv::Size size);

 private:
  int classes_;
  torch::nn::Sequential enc1{nullptr}, enc2{nullptr}, enc3{nullptr}, enc4{nullptr},
      bottleneck{nullptr};
  torch::nn::Sequential dec4{nullptr}, dec3{nullptr}, dec2{nullptr}, dec1{nullptr};
  torch::nn::Conv2d head{nullptr};
};
TORCH_MODULE(LiteUnet);

// ImageNet normalisation of a (B, 3, H, W) RGB tensor in [0, 1].
at::Tensor NormalizeImageNet(const at::Tensor& rgb01);

// An 8-bit BGR image resized to `size` (area averaging) as an RGB tensor (1, 3, H, W) in [0, 1]:
// what the segmenters feed their networks.
at::Tensor RgbTensor(const cv::Mat& bgr, cv::Size size);

// Every batch norm layer below `module` (itself excluded), in the module's order.
std::vector<torch::nn::BatchNorm2dImpl*> BatchNormLayers(torch::nn::Module& module);

// Re-estimates the running mean and variance of every batch norm layer of `net` on the frames
// `next_frame(image)` gives, one at a time, until it returns false (8-bit BGR, any size: each is
// resized to the network's input size as the segmenter resizes it), without labels: AdaBN (Li
// et al., "Adaptive Batch Normalization for practical domain adaptation", 2018). The learnt
// weights are untouched; only the statistics the layers normalise with at inference move from
// the training frames' to these frames'. Each layer's statistics become the average over
// batches of `batch` frames (the last one may be smaller) of that batch's statistics, as
// PyTorch's cumulative average (momentum None) makes them. The frames are read a batch at a
// time, so a long video costs one batch of memory. Returns the number of frames; leaves `net`
// in eval mode. Throws InputError when there is no frame (the statistics untouched) or one is
// not 8-bit BGR ("frame N"; after the first batch the statistics are then partly re-estimated);
// `batch` must be >= 1 (a check).
int AdaptBatchNormStatistics(LiteUnet& net, const std::function<bool(cv::Mat&)>& next_frame,
                             int batch = 8);

// Saves the parameters and buffers (as float16 when `half`, halving the file) with LibTorch's
// archive format; the class count is stored with them. Throws InputError if unwritable.
void SaveLiteUnet(LiteUnet& net, const std::string& path, bool half);
// Loads what SaveLiteUnet wrote (float32 in memory, eval mode). Throws InputError naming the
// path for a missing or foreign file.
LiteUnet LoadLiteUnet(const std::string& path);

}  // namespace endoscale
