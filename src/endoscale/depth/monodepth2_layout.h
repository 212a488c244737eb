#pragma once

// Monodepth2's depth network (Godard et al. 2019) layer by layer: channels, kernels, strides
// and the official repository's parameter names. The one definition of the architecture: the
// inference network (monodepth2_network.h) reads a checkpoint by it, and the training modules
// (train/monodepth2_model.h) are built from it, so that what one writes the other reads. Light
// header: no LibTorch.
//
//   encoder.pth  torchvision's resnet18 under "encoder.": conv1 7x7/2 + bn1 (3 x input_images
//                channels in), layer1..4 of two BasicBlocks each (conv1 3x3 + bn1, conv2 3x3 +
//                bn2, downsample.0 1x1 + downsample.1 where the shape changes), fc.
//   depth.pth    "decoder.<n>.conv.conv" (n = 0..9): the up-convolutions for levels i = 4..0,
//                j = 0 (from the coarser level) then j = 1 (after the skip concatenation);
//                "decoder.<10 + s>.conv" (s = 0..3): the disparity heads. All 3x3 with bias,
//                after a reflection padding of 1 (so their own padding is 0).

#include <optional>
#include <string>
#include <vector>

namespace endoscale::monodepth2 {

// Feature channels: the encoder's five outputs (relu(bn1(conv1)) at 1/2, layer1..4 at
// 1/4..1/32) and the decoder's five levels (i = 0..4).
inline constexpr int kEncoderChannels[5] = {64, 64, 128, 256, 512};
inline constexpr int kDecoderChannels[5] = {16, 32, 64, 128, 256};

// A convolution: <name>.weight (out x in x kernel x kernel), and <name>.bias (out) with a bias.
struct ConvLayer {
  std::string name;
  int in = 0, out = 0, kernel = 1, stride = 1, padding = 0;
  bool bias = false;
};

// A bias-free convolution followed by batch norm <bn>.weight, .bias, .running_mean and
// .running_var (conv.out channels each).
struct ConvBnLayer {
  ConvLayer conv;
  std::string bn;
};

// ResNet18's BasicBlock: relu(bn1(conv1(x))), then bn2(conv2(.)) plus x (projected by the
// downsample where the stride or the channels change), relu.
struct BasicBlockLayers {
  ConvBnLayer conv1, conv2;
  std::optional<ConvBnLayer> downsample;
};

// The stem, conv1 + bn1, for `input_images` stacked RGB images (1 for depth, 2 for pose), under
// "encoder.".
ConvBnLayer EncoderStem(int input_images);

// layer1.0, layer1.1, ..., layer4.1, in forward order, under "encoder.".
std::vector<BasicBlockLayers> EncoderBlocks();

// decoder.0..9 ("decoder.<n>.conv.conv"), in the order n.
std::vector<ConvLayer> DecoderUpconvs();

// decoder.10..13 ("decoder.<10 + s>.conv"), s = 0..3: kDecoderChannels[s] -> 1.
std::vector<ConvLayer> DecoderDispconvs();

}  // namespace endoscale::monodepth2
