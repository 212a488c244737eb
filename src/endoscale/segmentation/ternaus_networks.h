#pragma once

// The EndoVis 2017 instrument-segmentation winners' networks (Shvets, Rakhlin, Kalinin &
// Iglovikov 2018, repository robot-surgery-segmentation; UNet11 as in the paper this project
// implements), evaluated with ATen operators on the weights of their checkpoints. Heavy header
// (ATen): include it only where tensors are handled.
//
// Every network takes the ImageNet-normalised RGB image (applied in Forward) and gives, per
// pixel, one logit (binary) or log-softmax scores over the classes (parts: 4, instruments: 8).
// Parameter names are that repository's models.py's; the encoder is always read under its
// registered name ("encoder.<n>" for VGG, "encoder.layer1.0.conv1" for AlbuNet's ResNet34,
// "encoder1.0.conv1" for LinkNet34's), whichever aliases the file also holds.
//
// - UNet11: VGG11's convolutions (3x3 + ReLU) in five stages [64 | 128 | 256, 256 | 512, 512 |
//   512, 512], 2x2 max pooling between; center = DecoderBlock(pool(conv5)); dec5..dec2 =
//   DecoderBlock(cat(previous, skip)); dec1 = ConvRelu(cat(dec2, conv1)); final 1x1.
// - UNet16: the same on VGG16's stages [64, 64 | 128, 128 | 256 x 3 | 512 x 3 | 512 x 3].
// - AlbuNet: ResNet34's conv1 (7x7 / 2) + BN + ReLU + 2x2 max pooling, then layer1..4 as the
//   skips; center = DecoderBlock(pool(layer4)), dec5..dec2 with skips, dec1 = DecoderBlock(dec2)
//   without one, dec0 = ConvRelu; final 1x1. Sides must be multiples of 64.
// - LinkNet34: ResNet34's stem (conv1, BN, ReLU, 3x3 / 2 max pooling) and layer1..4 =
//   encoder1..4; decoder_i = 1x1 conv (C -> C/4) + BN + ReLU, ConvTranspose 4 / 2 (padding 1) +
//   BN + ReLU, 1x1 conv + BN + ReLU, added to the skip; then ConvTranspose 3 / 2 (no padding),
//   ReLU, 3x3 conv (no padding), ReLU, 2x2 conv (padding 1).
// DecoderBlock(in, mid, out), in one of three forms told apart by the file's shapes:
// - ConvRelu(in, mid), ConvTranspose2d(mid, out, 4, stride 2, padding 1), ReLU
//   (robot-surgery-segmentation's is_deconv=True: its UNet11 and UNet16);
// - ConvRelu(in, mid), ConvTranspose2d(mid, out, 3, stride 2, padding 1, output padding 1),
//   ReLU (the TernausNet package's UNet11);
// - bilinear 2x upsampling (align_corners false), ConvRelu(in, mid), ConvRelu(mid, out)
//   (is_deconv=False: AlbuNet's default, the TernausNet package's UNet16).
// Batch norm (ResNet34's, LinkNet's decoders) is folded into the convolutions at load, and the
// transposed convolutions run as ordinary ones into their four output phases.

#include <ATen/core/Tensor.h>

#include <string>
#include <vector>

#include "endoscale/checkpoint/checkpoint.h"

namespace endoscale {

enum class TernausArchitecture { kUNet11, kUNet16, kAlbuNet, kLinkNet34 };

// "unet11", "unet16", "albunet", "linknet34"; ParseTernausArchitecture throws InputError naming
// `what` for any other name.
const char* ToString(TernausArchitecture architecture);
TernausArchitecture ParseTernausArchitecture(const std::string& name, const std::string& what);

enum class DecoderUpsampling {
  kDeconvKernel4,  // ConvTranspose2d(kernel 4, stride 2, padding 1)
  kDeconvKernel3,  // ConvTranspose2d(kernel 3, stride 2, padding 1, output padding 1)
  kBilinear,       // bilinear upsampling, then two ConvRelu
};
const char* ToString(DecoderUpsampling upsampling);

struct TernausNetworkOptions {
  std::string device = "cpu";
  bool bfloat16 = false;      // weights and activations in bf16 (CPUs with AVX512-BF16 / AMX)
  bool channels_last = true;  // NHWC memory layout (faster convolutions on CPU)
};

class TernausNetwork {
 public:
  // From a state dict (a checkpoint's "model" entry, "module." removed). The number of classes
  // is read from the final layer, the decoder's form from its first block. Throws InputError
  // naming the file and a missing or misshapen parameter.
  TernausNetwork(TernausArchitecture architecture, const StateDict& state,
                 const TernausNetworkOptions& options = {});
  static TernausNetwork FromCheckpoint(TernausArchitecture architecture, const std::string& path,
                                       const TernausNetworkOptions& options = {});

  // rgb: N x 3 x H x W float32 in [0, 1], H and W multiples of input_multiple() (InputError
  // otherwise). ImageNet normalisation is applied here. Returns N x classes x H x W float32 on
  // the CPU: log-softmax over classes (> 1) or the logit.
  at::Tensor Forward(const at::Tensor& rgb) const;

  int num_classes() const { return num_classes_; }
  int input_multiple() const { return architecture_ == TernausArchitecture::kAlbuNet ? 64 : 32; }
  TernausArchitecture architecture() const { return architecture_; }
  DecoderUpsampling upsampling() const { return upsampling_; }

  struct Conv {
    at::Tensor weight, bias;
    int stride = 1, padding = 0, output_padding = 0;
    bool transposed = false;  // as loaded: ConvTranspose2d's weight (in x out x k x k)
    // As run: a transposed convolution's four output phases (ToPhaseConvolution), whose output
    // is 2 H + phase_output_padding.
    bool phases = false;
    int phase_output_padding = 0;
  };
  struct DecoderBlock {
    Conv first, second;  // ConvRelu and ConvTranspose, or the two ConvRelu after upsampling
  };
  struct ResidualBlock {  // ResNet's BasicBlock, batch norm folded
    Conv conv1, conv2, downsample;
    bool has_downsample = false;
  };
  struct LinkDecoder {  // LinkNet's DecoderBlockLinkNet, batch norm folded
    Conv conv1, deconv2, conv3;
  };

 private:
  at::Tensor Prepare(const at::Tensor& t) const;
  at::Tensor Run(const Conv& c, const at::Tensor& x) const;
  at::Tensor RunDecoder(const DecoderBlock& b, const at::Tensor& x) const;
  at::Tensor RunResNetLayers(at::Tensor x, std::vector<at::Tensor>& skips) const;
  at::Tensor ForwardVgg(const at::Tensor& x) const;
  at::Tensor ForwardAlbuNet(const at::Tensor& x) const;
  at::Tensor ForwardLinkNet(const at::Tensor& x) const;

  TernausArchitecture architecture_;
  TernausNetworkOptions options_;
  DecoderUpsampling upsampling_ = DecoderUpsampling::kDeconvKernel4;
  std::vector<std::vector<Conv>> vgg_stages_;              // UNet11 / UNet16: 5 stages of 3x3 convs
  Conv stem_;                                              // ResNet34's conv1 with bn1
  std::vector<std::vector<ResidualBlock>> resnet_layers_;  // layer1..4: 3, 4, 6, 3 blocks
  std::vector<DecoderBlock> decoder_;                      // center, dec5 .. dec2 (dec1: AlbuNet)
  Conv last_conv_relu_;                                    // dec1 (UNet) / dec0 (AlbuNet)
  std::vector<LinkDecoder> link_decoders_;                 // decoder4 .. decoder1
  Conv final_deconv_, final_conv2_;                        // LinkNet's head
  Conv final_;
  int num_classes_ = 0;
};

}  // namespace endoscale
