#include "endoscale/segmentation/ternaus_networks.h"

#include <ATen/ATen.h>

#include "endoscale/core/errors.h"

namespace endoscale {

const char* ToString(TernausArchitecture architecture) {
  switch (architecture) {
    case TernausArchitecture::kUNet11:
      return "unet11";
    case TernausArchitecture::kUNet16:
      return "unet16";
    case TernausArchitecture::kAlbuNet:
      return "albunet";
    case TernausArchitecture::kLinkNet34:
      return "linknet34";
  }
  return "?";
}

TernausArchitecture ParseTernausArchitecture(const std::string& name, const std::string& what) {
  for (auto a : {TernausArchitecture::kUNet11, TernausArchitecture::kUNet16,
                 TernausArchitecture::kAlbuNet, TernausArchitecture::kLinkNet34}) {
    if (name == ToString(a)) return a;
  }
  throw OptionError(what, "'" + name + "' is not unet11, unet16, albunet or linknet34");
}

const char* ToString(DecoderUpsampling upsampling) {
  switch (upsampling) {
    case DecoderUpsampling::kDeconvKernel4:
      return "transposed convolution, kernel 4";
    case DecoderUpsampling::kDeconvKernel3:
      return "transposed convolution, kernel 3";
    case DecoderUpsampling::kBilinear:
      return "bilinear upsampling";
  }
  return "?";
}

namespace {

using Conv = TernausNetwork::Conv;
constexpr int kFilters = 32;  // num_filters, every network's default

Conv LoadConv(const StateDict& s, const std::string& name, int out, int in, int k, int stride,
              int padding, bool bias = true) {
  Conv c;
  c.weight = RequireTensor(s, name + ".weight", {out, in, k, k});
  if (bias) c.bias = RequireTensor(s, name + ".bias", {out});
  c.stride = stride;
  c.padding = padding;
  return c;
}

// ConvTranspose2d weights are in x out x k x k.
Conv LoadTransposed(const StateDict& s, const std::string& name, int in, int out, int k, int stride,
                    int padding, int output_padding) {
  Conv c;
  c.weight = RequireTensor(s, name + ".weight", {in, out, k, k});
  c.bias = RequireTensor(s, name + ".bias", {out});
  c.stride = stride;
  c.padding = padding;
  c.output_padding = output_padding;
  c.transposed = true;
  return c;
}

// The convolution with the batch norm `bn` of `s` folded in (checkpoint.h's FoldBatchNorm).
Conv FoldBatchNorm(Conv c, const StateDict& s, const std::string& bn, int channels) {
  endoscale::FoldBatchNorm(c.weight, c.bias, RequireTensor(s, bn + ".weight", {channels}),
                           RequireTensor(s, bn + ".bias", {channels}),
                           RequireTensor(s, bn + ".running_mean", {channels}),
                           RequireTensor(s, bn + ".running_var", {channels}), c.transposed);
  return c;
}

// A stride-2 transposed convolution as one ordinary 3x3 convolution into its four output
// phases, then a pixel shuffle. ConvTranspose2d(k, stride 2, padding p) gives
//   y[n] = sum_m x[m] w[n + p - 2 m],
// so the output phase a = n mod 2 at n = 2 i + a reads x[i + d] with tap t = a + p - 2 d
// (0 <= t < k); for k <= 4 and p <= 1, d is in {-1, 0, 1}: a 3x3 kernel over x padded by one,
// zero where no tap falls. LibTorch 1.13 runs transposed convolutions on the CPU by im2col
// (measured: most of UNet11's time); the ordinary convolution takes oneDNN's kernels, and bf16.
// The phase channels are ordered (out, a, b), as pixel_shuffle expects.
Conv ToPhaseConvolution(const Conv& t) {
  ENDOSCALE_CHECK(t.transposed && t.stride == 2, "a stride-2 transposed convolution");
  const int64_t in = t.weight.size(0), out = t.weight.size(1), k = t.weight.size(2);
  at::Tensor phases = at::zeros({out, 2, 2, in, 3, 3}, t.weight.options());
  for (int a = 0; a < 2; ++a) {
    for (int b = 0; b < 2; ++b) {
      for (int dy = 0; dy < 3; ++dy) {
        for (int dx = 0; dx < 3; ++dx) {
          const int64_t ty = a + t.padding - 2 * (dy - 1), tx = b + t.padding - 2 * (dx - 1);
          if (ty < 0 || ty >= k || tx < 0 || tx >= k) continue;
          // w[c][o][ty][tx] -> phases[o][a][b][c][dy][dx]
          phases.select(1, a).select(1, b).select(2, dy).select(2, dx).copy_(
              t.weight.select(2, ty).select(2, tx).t());
        }
      }
    }
  }
  Conv c;
  c.weight = phases.reshape({out * 4, in, 3, 3}).contiguous();
  c.bias = t.bias.repeat_interleave(4);
  c.stride = 1;
  c.padding = 1;
  c.phase_output_padding = t.output_padding - 2 * t.padding + static_cast<int>(k) - 2;
  c.phases = true;
  return c;
}

// The decoder's form, from its first block (`center`).
DecoderUpsampling DetectUpsampling(const StateDict& s) {
  const auto up = s.tensors.find("center.block.1.weight");
  if (up != s.tensors.end()) {
    const at::Tensor& w = up->second;
    if (w.dim() == 4 && w.size(3) == 4) return DecoderUpsampling::kDeconvKernel4;
    if (w.dim() == 4 && w.size(3) == 3) return DecoderUpsampling::kDeconvKernel3;
    throw InputError(s.source, "parameter center.block.1.weight has shape " +
                                   ShapeString(w.sizes()) +
                                   ", expected a transposed convolution of kernel 4 "
                                   "(robot-surgery-segmentation) or 3 (the TernausNet package)");
  }
  if (s.tensors.count("center.block.1.conv.weight")) return DecoderUpsampling::kBilinear;
  throw InputError(s.source,
                   "parameter center.block.1.weight (transposed convolution) or "
                   "center.block.1.conv.weight (bilinear decoder) is missing: not a UNet11, "
                   "UNet16 or AlbuNet checkpoint of robot-surgery-segmentation or TernausNet");
}

TernausNetwork::DecoderBlock LoadDecoderBlock(const StateDict& s, const std::string& name, int in,
                                              int mid, int out, DecoderUpsampling up) {
  TernausNetwork::DecoderBlock b;
  if (up == DecoderUpsampling::kBilinear) {
    b.first = LoadConv(s, name + ".block.1.conv", mid, in, 3, 1, 1);
    b.second = LoadConv(s, name + ".block.2.conv", out, mid, 3, 1, 1);
  } else {
    const bool k4 = up == DecoderUpsampling::kDeconvKernel4;
    b.first = LoadConv(s, name + ".block.0.conv", mid, in, 3, 1, 1);
    b.second = LoadTransposed(s, name + ".block.1", mid, out, k4 ? 4 : 3, 2, 1, k4 ? 0 : 1);
  }
  return b;
}

// ResNet34's layer1..4 under `prefix` + "1".."4" (AlbuNet: "encoder.layer", LinkNet34:
// "encoder"), batch norm folded.
std::vector<std::vector<TernausNetwork::ResidualBlock>> LoadResNet34Layers(
    const StateDict& s, const std::string& prefix) {
  constexpr int kBlocks[4] = {3, 4, 6, 3};
  constexpr int kChannels[4] = {64, 128, 256, 512};
  std::vector<std::vector<TernausNetwork::ResidualBlock>> layers(4);
  int in = 64;
  for (int l = 0; l < 4; ++l) {
    const int out = kChannels[l];
    for (int b = 0; b < kBlocks[l]; ++b) {
      const std::string p = prefix + std::to_string(l + 1) + "." + std::to_string(b);
      const int stride = (l > 0 && b == 0) ? 2 : 1;
      TernausNetwork::ResidualBlock block;
      block.conv1 = FoldBatchNorm(LoadConv(s, p + ".conv1", out, in, 3, stride, 1, false), s,
                                  p + ".bn1", out);
      block.conv2 =
          FoldBatchNorm(LoadConv(s, p + ".conv2", out, out, 3, 1, 1, false), s, p + ".bn2", out);
      if (stride != 1 || in != out) {
        block.has_downsample = true;
        block.downsample =
            FoldBatchNorm(LoadConv(s, p + ".downsample.0", out, in, 1, stride, 0, false), s,
                          p + ".downsample.1", out);
      }
      layers[l].push_back(std::move(block));
      in = out;
    }
  }
  return layers;
}

// The final layer's classes: final.weight (classes x in x k x k) of the given in and k.
int ClassesOf(const StateDict& s, const std::string& name, int in, int k) {
  const at::Tensor w = RequireTensor(s, name + ".weight", {});
  if (w.dim() != 4 || w.size(1) != in || w.size(2) != k || w.size(3) != k || w.size(0) < 1) {
    throw InputError(s.source, "parameter " + name + ".weight has shape " + ShapeString(w.sizes()) +
                                   ", expected [classes, " + std::to_string(in) + ", " +
                                   std::to_string(k) + ", " + std::to_string(k) + "]");
  }
  return static_cast<int>(w.size(0));
}

}  // namespace

TernausNetwork::TernausNetwork(TernausArchitecture architecture, const StateDict& s,
                               const TernausNetworkOptions& options)
    : architecture_(architecture), options_(options) {
  const int f = kFilters;
  struct Block {
    const char* name;
    int in, mid, out;
  };
  std::vector<Block> blocks;
  switch (architecture) {
    case TernausArchitecture::kUNet11:
    case TernausArchitecture::kUNet16: {
      const bool vgg11 = architecture == TernausArchitecture::kUNet11;
      struct Layer {
        int index, in, out;  // index in torchvision's vgg11() / vgg16().features
      };
      const std::vector<std::vector<Layer>> stages =
          vgg11 ? std::vector<std::vector<Layer>>{{{0, 3, 64}},
                                                  {{3, 64, 128}},
                                                  {{6, 128, 256}, {8, 256, 256}},
                                                  {{11, 256, 512}, {13, 512, 512}},
                                                  {{16, 512, 512}, {18, 512, 512}}}
                : std::vector<std::vector<Layer>>{{{0, 3, 64}, {2, 64, 64}},
                                                  {{5, 64, 128}, {7, 128, 128}},
                                                  {{10, 128, 256}, {12, 256, 256}, {14, 256, 256}},
                                                  {{17, 256, 512}, {19, 512, 512}, {21, 512, 512}},
                                                  {{24, 512, 512}, {26, 512, 512}, {28, 512, 512}}};
      for (const auto& stage : stages) {
        vgg_stages_.emplace_back();
        for (const Layer& l : stage) {
          vgg_stages_.back().push_back(
              LoadConv(s, "encoder." + std::to_string(l.index), l.out, l.in, 3, 1, 1));
        }
      }
      blocks = {{"center", 512, 16 * f, 8 * f},
                {"dec5", 512 + 8 * f, 16 * f, 8 * f},
                {"dec4", 512 + 8 * f, 16 * f, vgg11 ? 4 * f : 8 * f},
                {"dec3", 256 + (vgg11 ? 4 : 8) * f, 8 * f, 2 * f},
                {"dec2", 128 + 2 * f, 4 * f, f}};
      last_conv_relu_ = LoadConv(s, "dec1.conv", f, 64 + f, 3, 1, 1);
      break;
    }
    case TernausArchitecture::kAlbuNet:
      stem_ =
          FoldBatchNorm(LoadConv(s, "encoder.conv1", 64, 3, 7, 2, 3, false), s, "encoder.bn1", 64);
      resnet_layers_ = LoadResNet34Layers(s, "encoder.layer");
      blocks = {{"center", 512, 16 * f, 8 * f},       {"dec5", 512 + 8 * f, 16 * f, 8 * f},
                {"dec4", 256 + 8 * f, 16 * f, 8 * f}, {"dec3", 128 + 8 * f, 8 * f, 2 * f},
                {"dec2", 64 + 2 * f, 4 * f, 4 * f},   {"dec1", 4 * f, 4 * f, f}};
      last_conv_relu_ = LoadConv(s, "dec0.conv", f, f, 3, 1, 1);
      break;
    case TernausArchitecture::kLinkNet34: {
      stem_ = FoldBatchNorm(LoadConv(s, "firstconv", 64, 3, 7, 2, 3, false), s, "firstbn", 64);
      resnet_layers_ = LoadResNet34Layers(s, "encoder");
      const int in[4] = {512, 256, 128, 64}, out[4] = {256, 128, 64, 64};
      for (int i = 0; i < 4; ++i) {
        const std::string p = "decoder" + std::to_string(4 - i);
        const int q = in[i] / 4;
        LinkDecoder d;
        d.conv1 = FoldBatchNorm(LoadConv(s, p + ".conv1", q, in[i], 1, 1, 0), s, p + ".norm1", q);
        d.deconv2 =
            FoldBatchNorm(LoadTransposed(s, p + ".deconv2", q, q, 4, 2, 1, 0), s, p + ".norm2", q);
        d.conv3 =
            FoldBatchNorm(LoadConv(s, p + ".conv3", out[i], q, 1, 1, 0), s, p + ".norm3", out[i]);
        link_decoders_.push_back(std::move(d));
      }
      final_deconv_ = LoadTransposed(s, "finaldeconv1", 64, 32, 3, 2, 0, 0);
      final_conv2_ = LoadConv(s, "finalconv2", 32, 32, 3, 1, 0);
      num_classes_ = ClassesOf(s, "finalconv3", 32, 2);
      final_ = LoadConv(s, "finalconv3", num_classes_, 32, 2, 1, 1);
      break;
    }
  }
  if (!blocks.empty()) {
    upsampling_ = DetectUpsampling(s);
    for (const Block& b : blocks) {
      decoder_.push_back(LoadDecoderBlock(s, b.name, b.in, b.mid, b.out, upsampling_));
    }
    num_classes_ = ClassesOf(s, "final", f, 1);
    final_ = LoadConv(s, "final", num_classes_, f, 1, 1, 0);
  }

  // Every weight once to the device, precision and layout inference uses; transposed
  // convolutions as their four phases.
  const auto prepare = [this](Conv& c) {
    if (c.transposed) c = ToPhaseConvolution(c);
    c.weight = Prepare(c.weight);
    if (c.bias.defined()) c.bias = Prepare(c.bias);
  };
  for (auto& stage : vgg_stages_) {
    for (Conv& c : stage) prepare(c);
  }
  if (stem_.weight.defined()) prepare(stem_);
  for (auto& layer : resnet_layers_) {
    for (ResidualBlock& b : layer) {
      prepare(b.conv1);
      prepare(b.conv2);
      if (b.has_downsample) prepare(b.downsample);
    }
  }
  for (DecoderBlock& b : decoder_) {
    prepare(b.first);
    prepare(b.second);
  }
  if (last_conv_relu_.weight.defined()) prepare(last_conv_relu_);
  for (LinkDecoder& d : link_decoders_) {
    prepare(d.conv1);
    prepare(d.deconv2);
    prepare(d.conv3);
  }
  if (final_deconv_.weight.defined()) prepare(final_deconv_);
  if (final_conv2_.weight.defined()) prepare(final_conv2_);
  prepare(final_);
}

TernausNetwork TernausNetwork::FromCheckpoint(TernausArchitecture architecture,
                                              const std::string& path,
                                              const TernausNetworkOptions& options) {
  return TernausNetwork(architecture, ExtractStateDict(LoadCheckpoint(path)), options);
}

at::Tensor TernausNetwork::Prepare(const at::Tensor& t) const {
  at::Tensor out = t.to(at::Device(options_.device));
  if (options_.bfloat16) out = out.to(at::kBFloat16);
  if (options_.channels_last && out.dim() == 4) {
    out = out.contiguous(at::MemoryFormat::ChannelsLast);
  }
  return out;
}

at::Tensor TernausNetwork::Run(const Conv& c, const at::Tensor& x) const {
  if (c.phases) {
    // Output 2 H + e (e = phase_output_padding, 0 or 1 here): the phases of 2 H + 2 e rows
    // from x padded by e more at the bottom and right, cropped.
    const int64_t e = c.phase_output_padding;
    ENDOSCALE_CHECK(e >= 0 && e <= 1, "phase convolution output padding 0 or 1");
    const at::Tensor padded = e ? at::constant_pad_nd(x, {0, e, 0, e}) : x;
    at::Tensor y = at::pixel_shuffle(at::conv2d(padded, c.weight, c.bias, 1, 1), 2);
    if (e) y = y.narrow(2, 0, 2 * x.size(2) + e).narrow(3, 0, 2 * x.size(3) + e);
    return options_.channels_last ? y.contiguous(at::MemoryFormat::ChannelsLast) : y;
  }
  ENDOSCALE_CHECK(!c.transposed, "transposed convolutions run as their phases");
  return at::conv2d(x, c.weight, c.bias, c.stride, c.padding);
}

at::Tensor TernausNetwork::RunDecoder(const DecoderBlock& b, const at::Tensor& x) const {
  if (upsampling_ == DecoderUpsampling::kBilinear) {
    const at::Tensor up =
        at::upsample_bilinear2d(x, {2 * x.size(2), 2 * x.size(3)}, /*align_corners=*/false);
    return at::relu(Run(b.second, at::relu(Run(b.first, up))));
  }
  return at::relu(Run(b.second, at::relu(Run(b.first, x))));
}

at::Tensor TernausNetwork::RunResNetLayers(at::Tensor x, std::vector<at::Tensor>& skips) const {
  for (const auto& layer : resnet_layers_) {
    for (const ResidualBlock& b : layer) {
      const at::Tensor identity = b.has_downsample ? Run(b.downsample, x) : x;
      x = at::relu(Run(b.conv2, at::relu(Run(b.conv1, x))) + identity);
    }
    skips.push_back(x);
  }
  return x;
}

at::Tensor TernausNetwork::ForwardVgg(const at::Tensor& x) const {
  std::vector<at::Tensor> skips;  // conv1 .. conv5
  at::Tensor y = x;
  for (size_t i = 0; i < vgg_stages_.size(); ++i) {
    if (i > 0) y = at::max_pool2d(y, 2, 2);
    for (const Conv& c : vgg_stages_[i]) y = at::relu(Run(c, y));
    skips.push_back(y);
  }
  y = RunDecoder(decoder_[0], at::max_pool2d(y, 2, 2));
  for (int i = 1; i <= 4; ++i) y = RunDecoder(decoder_[i], at::cat({y, skips[5 - i]}, 1));
  y = at::relu(Run(last_conv_relu_, at::cat({y, skips[0]}, 1)));
  return Run(final_, y);
}

at::Tensor TernausNetwork::ForwardAlbuNet(const at::Tensor& x) const {
  std::vector<at::Tensor> skips;  // conv2 .. conv5 (layer1 .. layer4)
  const at::Tensor conv1 = at::max_pool2d(at::relu(Run(stem_, x)), 2, 2);
  at::Tensor y = RunResNetLayers(conv1, skips);
  y = RunDecoder(decoder_[0], at::max_pool2d(y, 2, 2));
  for (int i = 1; i <= 4; ++i) y = RunDecoder(decoder_[i], at::cat({y, skips[4 - i]}, 1));
  y = RunDecoder(decoder_[5], y);
  y = at::relu(Run(last_conv_relu_, y));
  return Run(final_, y);
}

at::Tensor TernausNetwork::ForwardLinkNet(const at::Tensor& x) const {
  std::vector<at::Tensor> skips;  // e1 .. e4
  const at::Tensor stem = at::max_pool2d(at::relu(Run(stem_, x)), 3, 2, 1);
  at::Tensor y = RunResNetLayers(stem, skips);
  for (int i = 0; i < 4; ++i) {
    const LinkDecoder& d = link_decoders_[i];
    y = at::relu(Run(d.conv3, at::relu(Run(d.deconv2, at::relu(Run(d.conv1, y))))));
    if (i < 3) y = y + skips[2 - i];
  }
  y = at::relu(Run(final_deconv_, y));
  y = at::relu(Run(final_conv2_, y));
  return Run(final_, y);
}

at::Tensor TernausNetwork::Forward(const at::Tensor& rgb) const {
  const int m = input_multiple();
  if (rgb.dim() != 4 || rgb.size(1) != 3 || rgb.size(2) % m || rgb.size(3) % m ||
      rgb.size(2) == 0 || rgb.size(3) == 0) {
    throw InputError(std::string(ToString(architecture_)) + " input",
                     "expected N x 3 x H x W with H, W positive multiples of " + std::to_string(m));
  }
  const at::Device d(options_.device);
  const at::Tensor mean = at::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1}).to(d);
  const at::Tensor stdev = at::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1}).to(d);
  const at::Tensor x = Prepare((rgb.to(d) - mean) / stdev);
  at::Tensor y;
  switch (architecture_) {
    case TernausArchitecture::kUNet11:
    case TernausArchitecture::kUNet16:
      y = ForwardVgg(x);
      break;
    case TernausArchitecture::kAlbuNet:
      y = ForwardAlbuNet(x);
      break;
    case TernausArchitecture::kLinkNet34:
      y = ForwardLinkNet(x);
      break;
  }
  y = y.to(at::kCPU, at::kFloat);
  if (num_classes_ > 1) y = at::log_softmax(y, 1);
  return y.contiguous();
}

}  // namespace endoscale
