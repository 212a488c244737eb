#pragma once

// Monodepth2's depth network (Godard et al. 2019): a ResNet18 encoder and the multi-scale
// disparity decoder, evaluated with ATen operators on weights read from the official
// checkpoint files. Heavy header (ATen): include it only where tensors are handled.
//
// Encoder: x' = (x - 0.45) / 0.225 (optional), conv1 7x7/2 + BN + ReLU -> f0 (64 ch, H/2),
// maxpool 3x3/2, layer1..4 of two BasicBlocks each -> f1..f4 (64, 128, 256, 512 ch; H/4..H/32).
// Decoder, for i = 4..0: x = ELU(conv3x3(reflect_pad(x))) [upconv_i_0], nearest 2x upsampling,
// concatenation with f(i-1) for i > 0, ELU(conv3x3) [upconv_i_1]; disparity at scale s in 0..3:
// sigmoid(conv3x3(reflect_pad(x))). Parameter names are Monodepth2's: "encoder.layer1.0.conv1
// .weight" in encoder.pth and "decoder.<n>.conv.conv.weight" (the up-convolutions, n = 0..9 in
// the order i = 4..0, j = 0, 1) / "decoder.<10 + s>.conv.weight" (disparity heads) in depth.pth.

#include <ATen/core/Tensor.h>

#include <memory>
#include <string>
#include <vector>

#include "endoscale/checkpoint/checkpoint.h"
#include "endoscale/depth/int8_calibration.h"
#include "endoscale/depth/relative_depth.h"

namespace endoscale {

class Int8Encoder;

class Monodepth2Network {
 public:
  // Builds the network from the two state dicts; `options` says whether batch norm is folded
  // into the convolutions, the memory layout, the precision and the device. Precision int8
  // quantizes the encoder with `int8_ranges` (monodepth2_int8.h) and needs them, folded batch
  // norms and the CPU. Throws InputError naming the file and the parameter for a missing or
  // misshapen parameter, OptionError for int8 without ranges, folding or on another device.
  Monodepth2Network(const StateDict& encoder, const StateDict& decoder,
                    const RelativeDepthOptions& options,
                    const ActivationRanges* int8_ranges = nullptr);
  Monodepth2Network(Monodepth2Network&&) noexcept;
  ~Monodepth2Network();

  // Loads `encoder.pth` and `depth.pth` from `directory`; for int8, also its int8_ranges.json,
  // which must have been made on this encoder.pth (InputError otherwise, saying how to make it).
  static Monodepth2Network FromDirectory(const std::string& directory,
                                         const RelativeDepthOptions& options);

  // Runs the fp32 encoder on `rgb` (as Forward takes it) and widens `ranges` to every value of
  // the activations an int8 encoder quantizes (int8_calibration.h's names).
  void RecordEncoderRanges(const at::Tensor& rgb, ActivationRanges& ranges) const;

  // rgb: N x 3 x H x W float32 in [0, 1] (H, W multiples of 32; InputError otherwise). Returns
  // the sigmoid disparities at scales 0..num_scales-1 (scale s is H / 2^s), float32 on the CPU.
  std::vector<at::Tensor> Forward(const at::Tensor& rgb, int num_scales = 1) const;

  // The training size the encoder file records (0 when it does not).
  int trained_width() const { return trained_width_; }
  int trained_height() const { return trained_height_; }

  struct Conv {
    at::Tensor weight, bias;  // bias undefined for bias-free convolutions
    int stride = 1, padding = 0;
  };
  struct BatchNorm {
    at::Tensor weight, bias, mean, var;
  };
  struct ConvBn {  // a convolution and its batch norm (folded in when `folded`)
    Conv conv;
    BatchNorm bn;
    bool folded = false;
  };
  struct BasicBlock {
    std::string name;  // "layer1.0" .. "layer4.1"
    ConvBn conv1, conv2;
    bool has_downsample = false;
    ConvBn downsample;
  };

 private:
  at::Tensor RunConvBn(const ConvBn& layer, const at::Tensor& x) const;
  at::Tensor RunBlock(const BasicBlock& block, const at::Tensor& x,
                      ActivationRanges* record = nullptr) const;
  // The five features of the normalised input x, in fp32 (recording each activation's range
  // when `record` is given) or through the int8 encoder.
  std::vector<at::Tensor> Encode(const at::Tensor& x, ActivationRanges* record = nullptr) const;
  at::Tensor Prepare(const at::Tensor& t) const;

  RelativeDepthOptions options_;
  ConvBn conv1_;
  std::vector<BasicBlock> blocks_;  // layer1.0, layer1.1, ..., layer4.1
  std::vector<Conv> upconvs_;       // decoder.0..9
  std::vector<Conv> dispconvs_;     // decoder.10..13
  int trained_width_ = 0, trained_height_ = 0;
  std::unique_ptr<const Int8Encoder> int8_encoder_;  // set for precision int8
};

}  // namespace endoscale
