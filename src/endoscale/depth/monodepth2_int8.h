#pragma once

// Monodepth2's ResNet18 encoder in int8 (static quantization with LibTorch's quantized CPU
// engine: fbgemm where the build has it, else oneDNN): per-channel symmetric int8 weights
// (scale max|w_c| / 127), per-tensor affine uint8 activations from the calibration's ranges
// (int8_calibration.h), ReLUs fused into the convolutions, each block's sum and ReLU one
// quantized op. The decoder stays in fp32: the five features are dequantized for it. Why only
// the encoder: in python3-torch on a 2-core Zen 5 EPYC (the same engine) the int8 encoder ran
// 5x faster than fp32's (55 -> 10 ms at 320x256), the int8 decoder only 1.6x with twice the
// depth change, its cost being padding, upsampling and concatenation more than convolution
// (docs/results.md). Heavy header (ATen): include it only in the depth module's sources.

#include <ATen/core/Tensor.h>

#include <memory>
#include <vector>

#include "endoscale/depth/int8_calibration.h"
#include "endoscale/depth/monodepth2_network.h"

namespace endoscale {

class Int8Encoder {
 public:
  // Quantizes the encoder whose batch norms are folded (`stem`, `blocks`) with `ranges`. Throws
  // InputError naming the missing activation when `ranges` lacks one, or when this LibTorch has
  // no x86 quantized engine.
  Int8Encoder(const Monodepth2Network::ConvBn& stem,
              const std::vector<Monodepth2Network::BasicBlock>& blocks,
              const ActivationRanges& ranges);
  ~Int8Encoder();

  // x: N x 3 x H x W float32 on the CPU, normalised as the encoder's input. Returns the five
  // features (float32) as the fp32 encoder does.
  std::vector<at::Tensor> Encode(const at::Tensor& x) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace endoscale
