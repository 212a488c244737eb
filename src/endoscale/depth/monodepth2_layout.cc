#include "endoscale/depth/monodepth2_layout.h"

namespace endoscale::monodepth2 {

ConvBnLayer EncoderStem(int input_images) {
  return {{"encoder.conv1", 3 * input_images, kEncoderChannels[0], 7, 2, 3, false}, "encoder.bn1"};
}

std::vector<BasicBlockLayers> EncoderBlocks() {
  std::vector<BasicBlockLayers> blocks;
  int in = kEncoderChannels[0];
  for (int layer = 1; layer <= 4; ++layer) {
    const int out = kEncoderChannels[layer];
    for (int b = 0; b < 2; ++b) {
      const std::string p = "encoder.layer" + std::to_string(layer) + "." + std::to_string(b);
      const int stride = (layer > 1 && b == 0) ? 2 : 1;
      BasicBlockLayers block;
      block.conv1 = {{p + ".conv1", in, out, 3, stride, 1, false}, p + ".bn1"};
      block.conv2 = {{p + ".conv2", out, out, 3, 1, 1, false}, p + ".bn2"};
      if (stride != 1 || in != out) {
        block.downsample =
            ConvBnLayer{{p + ".downsample.0", in, out, 1, stride, 0, false}, p + ".downsample.1"};
      }
      blocks.push_back(block);
      in = out;
    }
  }
  return blocks;
}

std::vector<ConvLayer> DecoderUpconvs() {
  std::vector<ConvLayer> convs;
  int n = 0;
  for (int i = 4; i >= 0; --i) {
    const int in0 = i == 4 ? kEncoderChannels[4] : kDecoderChannels[i + 1];
    convs.push_back(
        {"decoder." + std::to_string(n++) + ".conv.conv", in0, kDecoderChannels[i], 3, 1, 0, true});
    const int in1 = kDecoderChannels[i] + (i > 0 ? kEncoderChannels[i - 1] : 0);
    convs.push_back(
        {"decoder." + std::to_string(n++) + ".conv.conv", in1, kDecoderChannels[i], 3, 1, 0, true});
  }
  return convs;
}

std::vector<ConvLayer> DecoderDispconvs() {
  std::vector<ConvLayer> convs;
  for (int s = 0; s < 4; ++s) {
    convs.push_back(
        {"decoder." + std::to_string(10 + s) + ".conv", kDecoderChannels[s], 1, 3, 1, 0, true});
  }
  return convs;
}

}  // namespace endoscale::monodepth2
