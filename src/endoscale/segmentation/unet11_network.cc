#include "endoscale/segmentation/unet11_network.h"

#include <ATen/ATen.h>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

constexpr int kFilters = 32;

// The encoder's layers by their alias, or by their index in vgg11().features.
at::Tensor EncoderParam(const StateDict& s, const std::string& alias, int index,
                        const std::string& kind, const std::vector<int64_t>& shape) {
  const std::string name = alias + "." + kind;
  if (s.tensors.count(name)) return RequireTensor(s, name, shape);
  return RequireTensor(s, "encoder." + std::to_string(index) + "." + kind, shape);
}

}  // namespace

Unet11Network::Unet11Network(const StateDict& s, const std::string& device) : device_(device) {
  const char* aliases[8] = {"conv1",  "conv2", "conv3s", "conv3",
                            "conv4s", "conv4", "conv5s", "conv5"};
  const int indices[8] = {0, 3, 6, 8, 11, 13, 16, 18};
  const int in_ch[8] = {3, 64, 128, 256, 256, 512, 512, 512};
  const int out_ch[8] = {64, 128, 256, 256, 512, 512, 512, 512};
  for (int i = 0; i < 8; ++i) {
    conv_[i] = {EncoderParam(s, aliases[i], indices[i], "weight", {out_ch[i], in_ch[i], 3, 3}),
                EncoderParam(s, aliases[i], indices[i], "bias", {out_ch[i]})};
  }
  const int f = kFilters;
  const char* blocks[5] = {"center", "dec5", "dec4", "dec3", "dec2"};
  const int b_in[5] = {f * 16, f * 24, f * 24, f * 12, f * 6};
  const int b_mid[5] = {f * 16, f * 16, f * 16, f * 8, f * 4};
  const int b_out[5] = {f * 8, f * 8, f * 4, f * 2, f};
  // The two published decoders differ only in the transposed convolution's kernel: the file
  // says which (the first block's weight), and every block must then agree.
  const at::Tensor first_up = RequireTensor(s, "center.block.1.weight", {});
  const int64_t k = first_up.dim() == 4 ? first_up.size(3) : 0;
  if (k == 4) {
    decoder_ = Unet11Decoder::kKernel4;
  } else if (k == 3) {
    decoder_ = Unet11Decoder::kKernel3;
  } else {
    throw InputError(s.source,
                     "parameter center.block.1.weight has shape " + ShapeString(first_up.sizes()) +
                         ", expected [512, 256, 4, 4] (robot-surgery-segmentation's UNet11) or "
                         "[512, 256, 3, 3] (the TernausNet package's)");
  }
  for (int i = 0; i < 5; ++i) {
    const std::string p = blocks[i];
    block_conv_[i] = {RequireTensor(s, p + ".block.0.conv.weight", {b_mid[i], b_in[i], 3, 3}),
                      RequireTensor(s, p + ".block.0.conv.bias", {b_mid[i]})};
    // ConvTranspose2d weights are in x out x k x k.
    block_transpose_[i] = {RequireTensor(s, p + ".block.1.weight", {b_mid[i], b_out[i], k, k}),
                           RequireTensor(s, p + ".block.1.bias", {b_out[i]})};
  }
  dec1_ = {RequireTensor(s, "dec1.conv.weight", {f, f * 3, 3, 3}),
           RequireTensor(s, "dec1.conv.bias", {f})};
  const at::Tensor final_weight = RequireTensor(s, "final.weight", {});
  if (final_weight.dim() != 4 || final_weight.size(1) != f || final_weight.size(2) != 1 ||
      final_weight.size(3) != 1) {
    throw InputError(s.source, "parameter final.weight must be classes x 32 x 1 x 1");
  }
  num_classes_ = static_cast<int>(final_weight.size(0));
  final_ = {final_weight, RequireTensor(s, "final.bias", {num_classes_})};
  const at::Device d(device_);
  const auto to = [&](Conv& c) {
    c.weight = c.weight.to(d);
    c.bias = c.bias.to(d);
  };
  for (auto& c : conv_) to(c);
  for (auto& c : block_conv_) to(c);
  for (auto& c : block_transpose_) to(c);
  to(dec1_);
  to(final_);
}

Unet11Network Unet11Network::FromCheckpoint(const std::string& path, const std::string& device) {
  return Unet11Network(ExtractStateDict(LoadCheckpoint(path)), device);
}

at::Tensor Unet11Network::Forward(const at::Tensor& rgb) const {
  if (rgb.dim() != 4 || rgb.size(1) != 3 || rgb.size(2) % 32 || rgb.size(3) % 32) {
    throw InputError("UNet11 input", "expected N x 3 x H x W with H, W multiples of 32");
  }
  const at::Device d(device_);
  const at::Tensor mean = at::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1}).to(d);
  const at::Tensor stdev = at::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1}).to(d);
  const at::Tensor x = (rgb.to(d) - mean) / stdev;
  const auto conv_relu = [](const Conv& c, const at::Tensor& in) {
    return at::relu(at::conv2d(in, c.weight, c.bias, 1, 1));
  };
  const auto pool = [](const at::Tensor& in) { return at::max_pool2d(in, 2, 2); };
  const auto block = [&](int i, const at::Tensor& in) {
    const at::Tensor y = conv_relu(block_conv_[i], in);
    // Both double the size: (H - 1) 2 - 2 + k + output_padding = 2 H.
    const int64_t output_padding = decoder_ == Unet11Decoder::kKernel3 ? 1 : 0;
    return at::relu(at::conv_transpose2d(y, block_transpose_[i].weight, block_transpose_[i].bias,
                                         /*stride=*/2, /*padding=*/1, output_padding));
  };
  const at::Tensor c1 = conv_relu(conv_[0], x);
  const at::Tensor c2 = conv_relu(conv_[1], pool(c1));
  const at::Tensor c3 = conv_relu(conv_[3], conv_relu(conv_[2], pool(c2)));
  const at::Tensor c4 = conv_relu(conv_[5], conv_relu(conv_[4], pool(c3)));
  const at::Tensor c5 = conv_relu(conv_[7], conv_relu(conv_[6], pool(c4)));
  at::Tensor y = block(0, pool(c5));
  y = block(1, at::cat({y, c5}, 1));
  y = block(2, at::cat({y, c4}, 1));
  y = block(3, at::cat({y, c3}, 1));
  y = block(4, at::cat({y, c2}, 1));
  y = conv_relu(dec1_, at::cat({y, c1}, 1));
  y = at::conv2d(y, final_.weight, final_.bias);
  if (num_classes_ > 1) y = at::log_softmax(y, 1);
  return y.to(at::kCPU).contiguous();
}

}  // namespace endoscale
