#include "endoscale/depth/monodepth2_network.h"

#include <ATen/ATen.h>

#include "endoscale/core/errors.h"
#include "endoscale/depth/monodepth2_layout.h"

namespace endoscale {
namespace {

constexpr double kBatchNormEps = 1e-5;  // torchvision's BatchNorm2d default

Monodepth2Network::Conv LoadConv(const StateDict& s, const monodepth2::ConvLayer& layer) {
  Monodepth2Network::Conv c;
  c.weight =
      RequireTensor(s, layer.name + ".weight", {layer.out, layer.in, layer.kernel, layer.kernel});
  if (layer.bias) c.bias = RequireTensor(s, layer.name + ".bias", {layer.out});
  c.stride = layer.stride;
  c.padding = layer.padding;
  return c;
}

Monodepth2Network::BatchNorm LoadBn(const StateDict& s, const std::string& name, int ch) {
  return {RequireTensor(s, name + ".weight", {ch}), RequireTensor(s, name + ".bias", {ch}),
          RequireTensor(s, name + ".running_mean", {ch}),
          RequireTensor(s, name + ".running_var", {ch})};
}

// The layer with its batch norm folded into the convolution (checkpoint.h).
Monodepth2Network::ConvBn Fold(Monodepth2Network::ConvBn layer) {
  FoldBatchNorm(layer.conv.weight, layer.conv.bias, layer.bn.weight, layer.bn.bias, layer.bn.mean,
                layer.bn.var);
  layer.folded = true;
  return layer;
}

Monodepth2Network::ConvBn LoadConvBn(const StateDict& s, const monodepth2::ConvBnLayer& spec,
                                     bool fold) {
  Monodepth2Network::ConvBn layer{LoadConv(s, spec.conv), LoadBn(s, spec.bn, spec.conv.out), false};
  return fold ? Fold(std::move(layer)) : layer;
}

int ExtraInt(const StateDict& s, const std::string& key) {
  const auto it = s.extras.find(key);
  return it != s.extras.end() && it->second.kind == PickleValue::Kind::kInt
             ? static_cast<int>(it->second.i)
             : 0;
}

// One pixel of reflection padding, by concatenating the mirrored rows and columns: exact, and
// in LibTorch 1.13 2-3 times faster than reflection_pad2d on NCHW tensors (much more on
// channels-last ones), which also has no CPU kernel for bf16.
at::Tensor ReflectionPad1(const at::Tensor& x) {
  const int64_t h = x.size(2), w = x.size(3);
  const at::Tensor rows = at::cat({x.narrow(2, 1, 1), x, x.narrow(2, h - 2, 1)}, 2);
  return at::cat({rows.narrow(3, 1, 1), rows, rows.narrow(3, w - 2, 1)}, 3);
}

}  // namespace

Monodepth2Network::Monodepth2Network(const StateDict& encoder, const StateDict& decoder,
                                     const RelativeDepthOptions& options)
    : options_(options) {
  options_.Check();
  const bool fold = options.fold_batchnorm;
  conv1_ = LoadConvBn(encoder, monodepth2::EncoderStem(1), fold);
  for (const monodepth2::BasicBlockLayers& spec : monodepth2::EncoderBlocks()) {
    BasicBlock block;
    block.conv1 = LoadConvBn(encoder, spec.conv1, fold);
    block.conv2 = LoadConvBn(encoder, spec.conv2, fold);
    if (spec.downsample) {
      block.has_downsample = true;
      block.downsample = LoadConvBn(encoder, *spec.downsample, fold);
    }
    blocks_.push_back(std::move(block));
  }
  for (const monodepth2::ConvLayer& spec : monodepth2::DecoderUpconvs()) {
    upconvs_.push_back(LoadConv(decoder, spec));
  }
  for (const monodepth2::ConvLayer& spec : monodepth2::DecoderDispconvs()) {
    dispconvs_.push_back(LoadConv(decoder, spec));
  }
  trained_width_ = ExtraInt(encoder, "width");
  trained_height_ = ExtraInt(encoder, "height");

  // Move every weight once to the device, layout and precision inference uses.
  const auto prep = [&](at::Tensor& t) {
    if (t.defined()) t = Prepare(t);
  };
  const auto prep_conv = [&](Conv& c) {
    prep(c.weight);
    prep(c.bias);
  };
  const auto prep_layer = [&](ConvBn& l) {
    prep_conv(l.conv);
    prep(l.bn.weight);
    prep(l.bn.bias);
    prep(l.bn.mean);
    prep(l.bn.var);
  };
  prep_layer(conv1_);
  for (auto& b : blocks_) {
    prep_layer(b.conv1);
    prep_layer(b.conv2);
    if (b.has_downsample) prep_layer(b.downsample);
  }
  for (auto& c : upconvs_) prep_conv(c);
  for (auto& c : dispconvs_) prep_conv(c);
}

Monodepth2Network Monodepth2Network::FromDirectory(const std::string& directory,
                                                   const RelativeDepthOptions& options) {
  const StateDictOptions no_wrapper{{}, ""};
  const StateDict encoder =
      ExtractStateDict(LoadCheckpoint(directory + "/encoder.pth"), no_wrapper);
  const StateDict decoder = ExtractStateDict(LoadCheckpoint(directory + "/depth.pth"), no_wrapper);
  return Monodepth2Network(encoder, decoder, options);
}

at::Tensor Monodepth2Network::Prepare(const at::Tensor& t) const {
  at::Tensor out = t.to(at::Device(options_.device));
  if (options_.precision == InferencePrecision::kBFloat16) out = out.to(at::kBFloat16);
  if (options_.channels_last && out.dim() == 4) {
    out = out.contiguous(at::MemoryFormat::ChannelsLast);
  }
  return out;
}

at::Tensor Monodepth2Network::RunConvBn(const ConvBn& layer, const at::Tensor& x) const {
  const Conv& c = layer.conv;
  at::Tensor y = at::conv2d(x, c.weight, c.bias, c.stride, c.padding);
  if (!layer.folded) {
    y = at::batch_norm(y, layer.bn.weight, layer.bn.bias, layer.bn.mean, layer.bn.var,
                       /*training=*/false, 0.1, kBatchNormEps, /*cudnn_enabled=*/true);
  }
  return y;
}

at::Tensor Monodepth2Network::RunBlock(const BasicBlock& block, const at::Tensor& x) const {
  at::Tensor y = at::relu(RunConvBn(block.conv1, x));
  y = RunConvBn(block.conv2, y);
  const at::Tensor identity = block.has_downsample ? RunConvBn(block.downsample, x) : x;
  return at::relu(y + identity);
}

std::vector<at::Tensor> Monodepth2Network::Forward(const at::Tensor& rgb, int num_scales) const {
  if (rgb.dim() != 4 || rgb.size(1) != 3) {
    throw InputError("Monodepth2 input",
                     "expected N x 3 x H x W, got " + std::to_string(rgb.dim()) + " dimensions");
  }
  if (rgb.size(2) % 32 || rgb.size(3) % 32 || rgb.size(2) == 0 || rgb.size(3) == 0) {
    throw InputError("Monodepth2 input", "height and width must be positive multiples of 32, got " +
                                             std::to_string(rgb.size(3)) + "x" +
                                             std::to_string(rgb.size(2)));
  }
  if (num_scales < 1 || num_scales > 4) throw InputError("num_scales", "must be in 1..4");
  at::Tensor x = Prepare(rgb);
  if (options_.normalization == InputNormalization::kMonodepth2) x = (x - 0.45) / 0.225;

  std::vector<at::Tensor> features;
  features.push_back(at::relu(RunConvBn(conv1_, x)));
  x = at::max_pool2d(features.back(), 3, 2, 1);
  for (size_t b = 0; b < blocks_.size(); ++b) {
    x = RunBlock(blocks_[b], x);
    if (b % 2 == 1) features.push_back(x);
  }

  const auto conv3x3 = [](const Conv& c, const at::Tensor& in) {
    return at::conv2d(ReflectionPad1(in), c.weight, c.bias);
  };
  std::vector<at::Tensor> disparities(num_scales);
  x = features[4];
  for (int i = 4, n = 0; i >= 0; --i) {
    x = conv3x3(upconvs_[n++], x);
    at::elu_(x);
    x = at::upsample_nearest2d(x, {2 * x.size(2), 2 * x.size(3)});
    if (i > 0) x = at::cat({x, features[i - 1]}, 1);
    x = conv3x3(upconvs_[n++], x);
    at::elu_(x);
    if (i < num_scales) {
      disparities[i] = at::sigmoid(conv3x3(dispconvs_[i], x)).to(at::kCPU, at::kFloat).contiguous();
    }
  }
  return disparities;
}

}  // namespace endoscale
