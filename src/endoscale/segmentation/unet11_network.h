#pragma once

// TernausNet-11 (Iglovikov & Shvets 2018; the paper's segmenter): a U-Net whose encoder is
// VGG11's convolutions, evaluated with ATen operators on weights from the original repository's
// checkpoints. Heavy header (ATen).
//
// Encoder: conv1 (3->64) | pool | conv2 (64->128) | pool | conv3s, conv3 (256) | pool |
// conv4s, conv4 (512) | pool | conv5s, conv5 (512), each 3x3 + ReLU; center = DecoderBlock(
// pool(conv5)); dec5..dec2 = DecoderBlock(cat(previous, skip)); dec1 = ConvRelu(cat(dec2,
// conv1)); final 1x1. DecoderBlock(in, mid, out) = ConvRelu(in, mid), ConvTranspose / 2, ReLU,
// in one of the two published variants, told apart by the kernel's shape in the file:
// - robot-surgery-segmentation's models.py (the EndoVis 2017 winners' code): kernel 4,
//   padding 1; its conv1..conv5 are nn.Sequential aliases ("conv3.0.weight", ...);
// - the TernausNet package: kernel 3, padding 1, output padding 1; aliases "conv1.weight",
//   "conv3s.weight", ....
// Both hold the encoder as "encoder.<n>", which is what is read. Output: log-softmax over
// classes (> 1) or the logit. Other names: "center.block.0.conv.weight", "center.block.1.weight",
// ..., "dec1.conv.weight", "final.weight".

#include <ATen/core/Tensor.h>

#include <string>

#include "endoscale/checkpoint/checkpoint.h"

namespace endoscale {

enum class Unet11Decoder {
  kKernel4,  // robot-surgery-segmentation: ConvTranspose2d(kernel 4, stride 2, padding 1)
  kKernel3,  // TernausNet package: ConvTranspose2d(kernel 3, stride 2, padding 1, output padding 1)
};

class Unet11Network {
 public:
  // From a state dict (a checkpoint's "model" entry, "module." removed). The number of classes
  // is read from final.weight. Throws InputError naming a missing or misshapen parameter.
  explicit Unet11Network(const StateDict& state, const std::string& device = "cpu");
  static Unet11Network FromCheckpoint(const std::string& path, const std::string& device = "cpu");

  // rgb: N x 3 x H x W in [0, 1] (H, W multiples of 32). ImageNet normalisation is applied here.
  // Returns N x classes x H x W float32 on the CPU.
  at::Tensor Forward(const at::Tensor& rgb) const;
  int num_classes() const { return num_classes_; }
  Unet11Decoder decoder() const { return decoder_; }

 private:
  struct Conv {
    at::Tensor weight, bias;
  };
  Conv conv_[8];             // conv1, conv2, conv3s, conv3, conv4s, conv4, conv5s, conv5
  Conv block_conv_[5];       // center, dec5 .. dec2: their ConvRelu
  Conv block_transpose_[5];  // and their ConvTranspose2d
  Conv dec1_, final_;
  int num_classes_ = 0;
  Unet11Decoder decoder_ = Unet11Decoder::kKernel4;
  std::string device_;
};

}  // namespace endoscale
